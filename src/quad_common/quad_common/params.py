"""Typed, range-checked parameters read from ROS 2 parameter YAML files.

Every node's parameters are declared once, as a :class:`ParamSchema`. The same schema
* validates a ROS parameter file at load time (the bring-up and the in-process simulator),
* declares the node's ROS parameters with descriptors (type, range, description),
* validates runtime changes (``set_parameters`` callbacks).

A file is ROS's format: ``node_name: {ros__parameters: {...}}`` with nested mappings flattened to dotted
names, and an optional ``/**`` section that applies to every node. Every declared parameter must be
present, except those with a default (a law's gains, declared once in its gains dataclass:
quad_common.gains): a missing value is an error, and a run's ``params.yaml`` states every value it used.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

WILDCARD_NODE = "/**"

#: Every number a parameter file can set stays within these magnitudes unless its own range is tighter:
#: no value above MAX_MAGNITUDE, and a value that must be positive is at least MIN_POSITIVE. With the
#: plausibility bounds on every input message (quad_common.validation: positions within 1e4 m, rates
#: within 1e3 rad/s, ...), the laws' products of gains, inverses and powers then stay far inside the
#: float64 range (about 1e308): a gain of 1e308, or a divisor of 1e-308, is refused before it can
#: overflow a law (tests: src/quad_common/test/test_param_bounds.py). Powers are bounded by their
#: exponents' own ranges (e.g. nftsmc.exponent_q).
MAX_MAGNITUDE = 1e6
MIN_POSITIVE = 1e-12


#: libyaml's parser where PyYAML was built with it (the PyPI wheels are): the same safe constructor and
#: resolvers (so the same values), about ten times faster to parse. Every process of a run reads its
#: parameter files at start-up, and the pure-Python parser was a fifth of the launcher's start-up CPU.
_SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Yaml12Loader(_SafeLoader):
    """PyYAML's safe loader with YAML 1.2's floats: ``1e-3`` and ``1e308`` are numbers (PyYAML follows YAML
    1.1, where a float needs a dot, so it read them as strings), as rcl's own parameter parser reads
    them."""


_Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def yaml_error_text(err: yaml.YAMLError) -> str:
    """A YAML error in one line: what is wrong and where (PyYAML's own text spans several lines)."""
    problem = getattr(err, "problem", None) or getattr(err, "context", None) or str(err).splitlines()[0]
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    return f"{problem} (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else problem


def load_yaml(text: str):
    """Parse YAML text as the project does everywhere (files, ``--set`` values, ``quad param set``,
    schedules): PyYAML's safe loader plus YAML 1.2's exponent floats. Raises yaml.YAMLError."""
    return yaml.load(text, Loader=_Yaml12Loader)


class ParameterError(ValueError):
    """A parameter value breaks a rule. The message names the file, node, parameter and rule."""

    def __init__(self, param: str, rule: str, *, node: str | None = None, source: str | None = None):
        self.param, self.rule, self.node, self.source = param, rule, node, source
        where = []
        if source:
            where.append(source if source.startswith("the command line") else f"file {source}")
        if node:
            where.append(f"node {node}")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(f"{prefix}parameter '{param}': {rule}")


def _bound_text(value: float, declared: float | None, infinite: str) -> str:
    """A bound as the schema declared it (``0.0``), or a project-wide cap (``1e+06``)."""
    if math.isinf(value):
        return infinite
    return repr(declared) if value == declared else f"{value:g}"


@dataclass(frozen=True)
class Param:
    """One declared parameter.

    ``kind`` is float, int, bool, str, or list (a list of floats). ``low``/``high`` bound numbers (and
    each element of a list); ``low_open``/``high_open`` make a bound strict. ``choices`` restricts
    strings. ``length`` fixes a list's length. ``default`` (None: none) stands in for a value a file
    does not set: a law's gains have their shipped values there (quad_common.gains), every other
    parameter must be set."""

    name: str
    kind: type
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] | None = None
    length: int | None = None
    item: type = float  # element kind of a list: float or str
    default: Any = None

    @property
    def numeric(self) -> bool:
        return self.kind in (float, int) or (self.kind is list and self.item is float)

    def effective_range(self) -> tuple[float, bool, float, bool]:
        """(low, low_open, high, high_open) as checked: the declared range within the project-wide
        magnitudes (MAX_MAGNITUDE, MIN_POSITIVE; integers keep their declared range only)."""
        low, low_open, high, high_open = self.low, self.low_open, self.high, self.high_open
        if self.kind is int:
            return (-math.inf if low is None else low), low_open, (math.inf if high is None else high), high_open
        if low is None or low < -MAX_MAGNITUDE:
            low, low_open = -MAX_MAGNITUDE, False
        elif low == 0.0 and low_open:
            low, low_open = MIN_POSITIVE, False
        if high is None or high > MAX_MAGNITUDE:
            high, high_open = MAX_MAGNITUDE, False
        return low, low_open, high, high_open

    def rule(self) -> str:
        """The constraint in words, for descriptors and error messages."""
        parts = [self.kind.__name__ if self.kind is not list else f"list of {self.item.__name__}s"]
        if self.length is not None:
            parts.append(f"of length {self.length}")
        if self.numeric:
            low, low_open, high, high_open = self.effective_range()
            if self.kind is not int or self.low is not None or self.high is not None:
                lo, hi = (_bound_text(low, self.low, "-inf"), _bound_text(high, self.high, "inf"))
                parts.append(f"in {'(' if low_open else '['}{lo}, {hi}{')' if high_open else ']'}")
        if self.choices:
            parts.append("one of " + ", ".join(self.choices))
        return " ".join(parts)

    def check(self, value: Any) -> Any:
        """Return the value converted to its kind, or raise ParameterError."""
        if self.kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(self.name, f"must be a bool, got {value!r}")
            return value
        if self.kind is str:
            if not isinstance(value, str):
                raise ParameterError(self.name, f"must be a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ParameterError(self.name, f"must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(self.name, f"must be an integer, got {value!r}")
            self._check_range(value)
            return value
        if self.kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(self.name, f"must be a number, got {value!r}")
            value = float(value)
            self._check_range(value)
            return value
        if self.kind is list:
            return self._check_list(value)
        raise TypeError(f"unsupported parameter kind {self.kind!r}")  # pragma: no cover - schema bug

    def _check_list(self, value: Any) -> list:
        if not isinstance(value, (list, tuple)):
            raise ParameterError(self.name, f"must be a list of numbers, got {value!r}")
        if self.length is not None and len(value) != self.length:
            raise ParameterError(self.name, f"must have {self.length} elements, got {len(value)}")
        if self.item is str:
            if not all(isinstance(item, str) for item in value):
                raise ParameterError(self.name, f"must be a list of strings, got {value!r}")
            return list(value)
        out = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                raise ParameterError(self.name, f"must be a list of numbers, got element {item!r}")
            item = float(item)
            self._check_range(item)
            out.append(item)
        return out

    def _check_range(self, value: float) -> None:
        if isinstance(value, float) and not math.isfinite(value):
            raise ParameterError(self.name, f"must be finite, got {value!r}")
        low, low_open, high, high_open = self.effective_range()
        lo_bad = value <= low if low_open else value < low
        hi_bad = value >= high if high_open else value > high
        if lo_bad or hi_bad:
            raise ParameterError(self.name, f"must be {self.rule()}, got {value!r}")


# A cross-parameter rule: takes the full value dict, returns None or (parameter name, rule broken).
CrossCheck = Callable[[Mapping[str, Any]], "tuple[str, str] | None"]


@dataclass(frozen=True)
class ParamSchema:
    params: tuple[Param, ...]
    checks: tuple[CrossCheck, ...] = field(default=())

    def __post_init__(self):
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate parameter names in schema: {names}")

    def __add__(self, other: ParamSchema) -> ParamSchema:
        return ParamSchema(self.params + other.params, self.checks + other.checks)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def get(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def validate(self, values: Mapping[str, Any], *, node: str | None = None, source: str | None = None,
                 allow_unknown: Iterable[str] = ()) -> dict[str, Any]:
        """Check a complete set of values; return them converted. Raises ParameterError."""
        allowed_extra = set(allow_unknown)
        out: dict[str, Any] = {}
        try:
            for p in self.params:
                if p.name in values:
                    out[p.name] = p.check(values[p.name])
                elif p.default is not None:
                    out[p.name] = p.check(p.default)
                else:
                    raise ParameterError(p.name, f"is missing (expected {p.rule()}: {p.description})")
            unknown = sorted(set(values) - set(out) - allowed_extra)
            if unknown:
                raise ParameterError(unknown[0], "is not a parameter of this node "
                                     f"(known: {', '.join(self.names)})")
            for check in self.checks:
                broken = check(out)
                if broken is not None:
                    raise ParameterError(*broken)
        except ParameterError as err:
            raise ParameterError(err.param, err.rule, node=node, source=source) from None
        return out

    def validate_change(self, current: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
        """Validate a runtime change of some parameters against the current full set."""
        merged = dict(current)
        merged.update(changes)
        return self.validate(merged)


def flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings to dotted names, as ROS 2 does for parameter files."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def nest(values: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted names back to nested mappings (the inverse of :func:`flatten`)."""
    out: dict[str, Any] = {}
    for name, value in values.items():
        node = out
        *parents, leaf = name.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def read_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a ROS 2 parameter YAML: node name -> flat parameter dict. Raises ParameterError."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ParameterError("<file>", f"cannot be read: {err.strerror}", source=source) from None
    except UnicodeDecodeError as err:
        raise ParameterError("<file>", f"is not text (UTF-8): {err.reason} at byte {err.start}",
                             source=source) from None
    try:
        data = load_yaml(text)
    except yaml.YAMLError as err:
        raise ParameterError("<file>", f"is not valid YAML: {yaml_error_text(err)}", source=source) from None
    if not isinstance(data, Mapping) or not data:
        raise ParameterError("<file>", "must be a mapping of node names to {ros__parameters: ...}",
                             source=source)
    nodes: dict[str, dict[str, Any]] = {}
    for node, body in data.items():
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise ParameterError("<file>", f"section {node!r} has no 'ros__parameters' mapping", source=source)
        params = body["ros__parameters"]
        if not isinstance(params, Mapping):
            raise ParameterError("<file>", f"section {node!r}: 'ros__parameters' must be a mapping",
                                 source=source)
        nodes[str(node).lstrip("/") if node != WILDCARD_NODE else WILDCARD_NODE] = flatten(params)
    return nodes


def parameters_for_node(files: Iterable[str | Path], node: str) -> tuple[dict[str, Any], dict[str, str]]:
    """Merge the ``/**`` and ``node`` sections of several files, later files winning (as ROS does).

    Returns the values and, for each value, the file it came from (for error messages)."""
    values: dict[str, Any] = {}
    origin: dict[str, str] = {}
    for path in files:
        sections = read_parameter_file(path)
        for section in (WILDCARD_NODE, node):
            for name, value in sections.get(section, {}).items():
                values[name] = value
                origin[name] = str(path)
    return values, origin


def load_node_parameters(files: Iterable[str | Path], node: str, schema: ParamSchema) -> dict[str, Any]:
    """Read, merge and validate the parameters of ``node``. Raises ParameterError naming the file."""
    files = list(files)
    values, origin = parameters_for_node(files, node)
    # Wildcard sections carry shared values (model, timing) that not every node declares.
    shared = set()
    for path in files:
        shared |= set(read_parameter_file(path).get(WILDCARD_NODE, {}))
    try:
        return schema.validate(values, node=node, allow_unknown=shared - set(schema.names))
    except ParameterError as err:
        source = origin.get(err.param) or ", ".join(str(f) for f in files)
        raise ParameterError(err.param, err.rule, node=node, source=source) from None


class _NoAliasDumper(yaml.SafeDumper):
    """rcl's parameter-file parser refuses YAML anchors and aliases, which PyYAML emits for shared lists."""

    def ignore_aliases(self, data):
        return True


def dump_parameter_file(sections: Mapping[str, Mapping[str, Any]]) -> str:
    """Write node name -> flat values as a ROS 2 parameter YAML (``/**`` first if present)."""
    doc = {node: {"ros__parameters": nest(values)} for node, values in sections.items()}
    return yaml.dump(doc, Dumper=_NoAliasDumper, sort_keys=False, default_flow_style=None)


# Reusable cross checks -------------------------------------------------------------------------------

def less_than(small: str, large: str) -> CrossCheck:
    def check(v):
        if not v[small] < v[large]:
            return small, f"must be less than '{large}' ({v[small]!r} >= {v[large]!r})"
        return None
    return check


def divides(rate_name: str, base_name: str) -> CrossCheck:
    """``base / rate`` must be a whole number (a loop rate must divide the tick rate)."""
    def check(v):
        ratio = v[base_name] / v[rate_name]
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            return rate_name, (f"must divide '{base_name}' ({v[base_name]!r} Hz / {v[rate_name]!r} Hz = "
                               f"{ratio:g} is not a whole number)")
        return None
    return check


def build(cls, values: Mapping[str, Any], prefix: str):
    """Construct dataclass ``cls`` from the parameters ``prefix.<field>`` (lists become tuples)."""
    import dataclasses

    kwargs = {}
    for f in dataclasses.fields(cls):
        value = values[f"{prefix}.{f.name}"]
        kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    return cls(**kwargs)

