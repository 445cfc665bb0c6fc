"""A law's gains, declared once: a frozen dataclass whose fields carry their metadata (pure: no rclpy).

Each field is declared with :func:`gain`: its default (the shipped value), a description, its unit, its
source (the paper's equation or table, the implementation notes, docs/tuning.md) and its range. From
that one declaration come

* the ROS parameters of the law, ``<law name>.<field>`` (:func:`gains_schema`: quad_common.params Params
  with the range, the default and the description; the node declares them with descriptors, the
  bring-up validates parameter files and runtime changes with them),
* the checks of the dataclass itself (:class:`Gains.__post_init__`: the same Params, then the law's
  cross-field ``rules``), so a law built in a test or a study is checked exactly as a parameter file is.

A rule across fields is a function of the gains (any object with the fields as attributes) returning
``None`` or ``(field, what is wrong)``; :func:`at_most` and :func:`exponents` build the common ones.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from quad_common.params import Param, ParameterError, ParamSchema

GAIN_KEY = "quad.gain"

Rule = Callable[[Any], "tuple[str, str] | None"]


@dataclass(frozen=True)
class GainInfo:
    """What :func:`gain` stores in a field's metadata."""

    description: str
    unit: str | None = None
    source: str | None = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] | None = None
    any_length: bool = False  # a sequence whose length may differ from its default's

    def text(self) -> str:
        unit = f" [{self.unit}]" if self.unit else ""
        source = f"; {self.source}" if self.source else ""
        return f"{self.description}{unit}{source}"


def gain(default, description: str, *, unit: str | None = None, source: str | None = None,
         low: float | None = None, high: float | None = None, low_open: bool = False, high_open: bool = False,
         choices: tuple[str, ...] | None = None, any_length: bool = False):
    """A field of a gains dataclass. ``default`` is the shipped value: a float, a bool, a string (give
    ``choices``) or a tuple (of floats, or of strings); a tuple keeps its length unless ``any_length``."""
    info = GainInfo(description, unit, source, low, high, low_open, high_open,
                    None if choices is None else tuple(choices), any_length)
    return dataclasses.field(default=default, metadata={GAIN_KEY: info})


class GainsError(TypeError):
    """A gains class is declared badly (a plugin's author's mistake, not a user's value)."""


def _param(f: dataclasses.Field, name: str) -> Param:
    info = f.metadata.get(GAIN_KEY)
    if not isinstance(info, GainInfo):
        raise GainsError(f"field '{f.name}' is not declared with quad_common.gains.gain()")
    default = f.default
    common = dict(description=info.text(), default=default)
    if isinstance(default, bool):
        return Param(name, bool, **common)
    if isinstance(default, (int, float)):
        return Param(name, float, low=info.low, high=info.high, low_open=info.low_open, high_open=info.high_open,
                     **common)
    if isinstance(default, str):
        return Param(name, str, choices=info.choices, **common)
    if isinstance(default, tuple) and default:
        item = str if all(isinstance(v, str) for v in default) else float
        if item is float and not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in default):
            raise GainsError(f"field '{f.name}': a tuple default holds floats or strings, got {default!r}")
        return Param(name, list, low=info.low, high=info.high, low_open=info.low_open, high_open=info.high_open,
                     length=None if info.any_length else len(default), item=item, **common)
    raise GainsError(f"field '{f.name}': the default {default!r} is not a float, bool, string or non-empty tuple")


def gain_params(cls, prefix: str | None = None) -> tuple[Param, ...]:
    """The Params of every field of ``cls``, named ``prefix.<field>`` (the bare field names without one).
    Raises GainsError if ``cls`` is not a dataclass of :func:`gain` fields with valid defaults."""
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise GainsError(f"{cls!r} is not a dataclass")
    fields = dataclasses.fields(cls)
    if not fields:
        raise GainsError(f"{cls.__name__} has no fields")
    params = tuple(_param(f, f.name if prefix is None else f"{prefix}.{f.name}") for f in fields)
    for p in params:
        try:
            p.check(p.default)
        except ParameterError as err:
            raise GainsError(f"the default of field '{p.name}' breaks its own rule: {err.rule}") from None
    return params


def _broken_rule(cls, values: Mapping[str, Any]) -> tuple[str, str] | None:
    gains = types.SimpleNamespace(**values)
    for rule in getattr(cls, "rules", ()):
        broken = rule(gains)
        if broken is not None:
            return broken
    return None


def gains_schema(cls, prefix: str) -> ParamSchema:
    """The ROS parameters ``prefix.<field>`` of gains class ``cls``, with its rules as cross checks."""
    params = gain_params(cls, prefix)
    names = [f.name for f in dataclasses.fields(cls)]
    broken = _broken_rule(cls, {f.name: f.default for f in dataclasses.fields(cls)})
    if broken is not None:
        raise GainsError(f"the defaults of {cls.__name__} break its rule on '{broken[0]}': {broken[1]}")

    def check(values):
        broken = _broken_rule(cls, {n: values[f"{prefix}.{n}"] for n in names})
        return None if broken is None else (f"{prefix}.{broken[0]}", broken[1])

    return ParamSchema(params, (check,))


class Gains:
    """Base of a gains dataclass (``@dataclass(frozen=True) class MyGains(Gains)``): construction checks
    every field against its declared range and then ``rules``, raising ParameterError (a ValueError)
    that names the field."""

    rules: ClassVar[tuple[Rule, ...]] = ()

    def __post_init__(self):
        for p in gain_params(type(self)):
            p.check(getattr(self, p.name))
        broken = _broken_rule(type(self), {f.name: getattr(self, f.name) for f in dataclasses.fields(self)})
        if broken is not None:
            raise ParameterError(*broken)


def at_most(small: str, large: str) -> Rule:
    """``small <= large`` (element by element for sequences)."""
    def rule(g):
        a, b = getattr(g, small), getattr(g, large)
        pairs = zip(a, b) if isinstance(a, (tuple, list)) else ((a, b),)
        if any(x > y for x, y in pairs):
            return small, f"must not exceed '{large}' (element by element) ({a!r} > {b!r})"
        return None
    return rule


def exponents(first: str, second: str, holds: Callable[[float, float], bool], text: str) -> Rule:
    """A rule on a pair of exponents (``holds(first, second)``), reported on ``first``."""
    def rule(g):
        p, q = getattr(g, first), getattr(g, second)
        if not holds(p, q):
            return first, f"{text} ({first}={p!r}, {second}={q!r})"
        return None
    return rule
