"""Laws found through Python entry points, one group per loop (quad_common.law_api.ENTRY_POINT_GROUPS).

Every law, the project's own included, is published by its distribution as an entry point whose name is
the law's name (what ``controller:=NAME`` selects) and whose object is a quad_common.law_api.LawSpec::

    [options.entry_points]                      # setup.cfg; or entry_points= in setup.py
    quad.laws.attitude =
        pd = quad_example_pd.law:LAW

:func:`discover` loads a loop's group once per process (nodes and the in-process oracle alike, so both
see the same laws) and checks each plugin before anything flies. A plugin is refused, with a
:class:`LawPluginError` naming the entry point and its distribution, when it

* fails to import, or its object is not a LawSpec of the same name;
* declares its parameters badly (a gains class that is not a quad_common.gains dataclass, a default
  outside its own range, a name that is not a parameter prefix);
* lacks a method of the loop's protocol, or raises or returns a non-finite number in a trial (reset,
  update, align, update again) with its default gains at hover;
* shares its name with a plugin of another distribution (both are named: neither is chosen silently).
"""

from __future__ import annotations

import importlib.metadata
import math
import re
from dataclasses import dataclass
from typing import Any

from quad_common.gains import GainsError, gains_schema
from quad_common.law_api import (
    ENTRY_POINT_GROUPS,
    AltitudeInputs,
    AttitudeInputs,
    AxisInputs,
    LawContext,
    LawSpec,
    PositionInputs,
)
from quad_common.model import QuadrotorParams
from quad_common.params import ParameterError

#: The methods every law offers (quad_common.law_api).
PROTOCOL = ("reset", "update", "align", "anti_windup", "set_gains")
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
#: Prefixes of the controller nodes' other parameters: no law may take one.
RESERVED = frozenset({"controller", "schedule", "model", "timing", "graph", "mapping", "command_filter",
                      "use_observer", "allocation"})

_ZERO_AXIS = AxisInputs(0.0, 0.0, 0.0, 0.0, 0.0)
_ZERO3 = (0.0, 0.0, 0.0)
#: A trial sample per loop: hover on the reference, with the loop's sample interval.
TRIAL = {
    "altitude": (AltitudeInputs(_ZERO_AXIS), 0.01),
    "position": (PositionInputs(_ZERO_AXIS, _ZERO_AXIS), 0.01),
    "attitude": (AttitudeInputs(_ZERO3, _ZERO3, _ZERO3, _ZERO3, _ZERO3, _ZERO3, 0.0), 0.002),
}


class LawPluginError(ParameterError):
    """A law plugin cannot be used; the message names it and what is wrong. A ParameterError, so every
    caller that reports a bad parameter (the CLI, a node's start-up) reports this one the same way."""

    def __init__(self, text: str):
        super().__init__("controller", text)


@dataclass(frozen=True)
class Plugin:
    """A law and where it came from."""

    spec: LawSpec
    origin: str  # "entry point NAME = VALUE of DIST VERSION"


def _distribution(ep) -> str:
    dist = getattr(ep, "dist", None)
    return "an unknown distribution" if dist is None else f"{dist.metadata['Name']} {dist.version}"


def origin_text(ep) -> str:
    return f"entry point '{ep.name} = {ep.value}' of {_distribution(ep)}"


def first_non_finite(value, path: str = "output") -> str | None:
    """Where a law's result holds a non-finite number ('output[1] = nan'), or None."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return None if math.isfinite(value) else f"{path} = {value!r}"
    if isinstance(value, (tuple, list)):
        for i, item in enumerate(value):
            bad = first_non_finite(item, f"{path}[{i}]")
            if bad is not None:
                return bad
        return None
    return f"{path} = {value!r} is not a number"


def trial(law, inputs, dt: float, previous_output=None) -> str | None:
    """What goes wrong (None: nothing) when ``law`` takes over from ``previous_output``: aligned to it,
    one update with ``inputs``. Without a previous output: one update, aligned to its own output, one
    more. ``law`` is changed: pass a copy of a law that flies."""
    try:
        if previous_output is None:
            out = law.update(inputs, dt)
            bad = first_non_finite(out)
            if bad is not None:
                return bad
            previous_output = out
        law.align(previous_output, inputs)
        return first_non_finite(law.update(inputs, dt), "output after align")
    except Exception as err:  # noqa: BLE001 - a plugin may raise anything: it is refused, with what it raised
        return f"{type(err).__name__}: {err}"


def check_spec(loop: str, spec: Any, name: str) -> str | None:
    """What is wrong with a law's spec (None: nothing), trial included."""
    if not isinstance(spec, LawSpec):
        return f"its object is a {type(spec).__name__}, not a quad_common.law_api.LawSpec"
    if spec.name != name:
        return f"its LawSpec is named {spec.name!r}, its entry point {name!r}: they must agree"
    if not _NAME.match(name) or name in RESERVED:
        return (f"the name {name!r} cannot prefix its parameters (lower case, digits and _, not one of "
                f"{', '.join(sorted(RESERVED))})")
    try:
        gains_schema(spec.gains, name)
        gains = spec.gains()
    except (GainsError, ParameterError) as err:
        return f"it declares its parameters badly: {err}"
    try:
        law = spec.build(gains, LawContext(QuadrotorParams()))
    except Exception as err:  # noqa: BLE001 - any failure of foreign code is reported
        return f"building it with its default gains raised {type(err).__name__}: {err}"
    missing = [m for m in PROTOCOL if not callable(getattr(law, m, None))]
    if missing:
        return f"its law lacks {', '.join(missing)} (the {loop} loop's protocol: {', '.join(PROTOCOL)})"
    try:
        law.reset()
    except Exception as err:  # noqa: BLE001
        return f"reset() raised {type(err).__name__}: {err}"
    bad = trial(law, *TRIAL[loop])
    return None if bad is None else f"a trial update at hover with its default gains failed: {bad}"


_CACHE: dict[str, tuple[Plugin, ...]] = {}


def discover(loop: str) -> tuple[Plugin, ...]:
    """Every law of ``loop``'s entry-point group, checked (cached per process). Raises LawPluginError."""
    if loop not in _CACHE:
        _CACHE[loop] = _load(loop)
    return _CACHE[loop]


def _load(loop: str) -> tuple[Plugin, ...]:
    group = ENTRY_POINT_GROUPS[loop]
    by_name: dict[str, list] = {}
    for ep in importlib.metadata.entry_points(group=group):
        by_name.setdefault(ep.name, []).append(ep)
    plugins = []
    for name, eps in sorted(by_name.items()):
        if len(eps) > 1:
            raise LawPluginError(f"two {loop} law plugins are named {name!r}, refused: "
                                 + " and ".join(origin_text(ep) for ep in eps) + "; uninstall one")
        ep = eps[0]
        try:
            spec = ep.load()
        except Exception as err:  # noqa: BLE001 - an import error of any kind names the plugin
            raise LawPluginError(f"the {loop} law plugin {origin_text(ep)} fails to import: "
                                 f"{type(err).__name__}: {err}") from None
        problem = check_spec(loop, spec, name)
        if problem is not None:
            raise LawPluginError(f"the {loop} law plugin {origin_text(ep)} is refused: {problem}")
        plugins.append(Plugin(spec, origin_text(ep)))
    if not plugins:
        raise LawPluginError(f"no {loop} law is installed (entry-point group {group}: is the venv built? "
                             "`make venv`)")
    return tuple(plugins)
