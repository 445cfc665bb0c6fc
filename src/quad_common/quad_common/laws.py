"""Law registries: every law a controller node offers, behind one interface per loop.

A loop (altitude, position, attitude) has several laws with the loop's interface (quad_common.law_api:
``reset()``, ``update(inputs, dt)``, ``align``, ``anti_windup``, ``set_gains``). Each is a
quad_common.law_api.LawSpec (its name, which prefixes its parameters, its gains dataclass and a
builder), so choosing a law is a lookup, not a branch (RotorPy's style), and a node can preload every
law of its loop and switch between them (ros2_control's semantics).

The node's parameters are ``controller`` (the active law's name), ``schedule`` and every law's gains,
generated from its gains dataclass (quad_common.gains).
"""

from __future__ import annotations

import copy
import threading
from collections.abc import Mapping
from typing import Any

from quad_common.gains import gains_schema
from quad_common.law_api import LawContext, LawSpec
from quad_common.law_plugins import discover, trial
from quad_common.mathops import SCALAR
from quad_common.params import Param, ParamSchema, build, load_yaml
from quad_common.shared_params import model_from_params


class LawRegistry:
    """The laws of one loop: those of the loop's entry-point group (quad_common.law_plugins.discover, on
    first use, so that a broken plugin is reported where parameters are, not at import), or ``specs``."""

    def __init__(self, loop: str, specs: tuple[LawSpec, ...] | None = None):
        self.loop = loop
        self._fixed = None if specs is None else self._index(specs)
        self._schema: tuple[Any, ParamSchema] | None = None

    def _index(self, specs) -> dict[str, LawSpec]:
        index = {s.name: s for s in specs}
        if len(index) != len(specs):
            raise ValueError(f"duplicate law names in the {self.loop} registry")
        return index

    @property
    def specs(self) -> dict[str, LawSpec]:
        if self._fixed is not None:
            return self._fixed
        return {p.spec.name: p.spec for p in discover(self.loop)}

    def origins(self) -> dict[str, str]:
        """Where each law comes from (its entry point and distribution)."""
        if self._fixed is not None:
            return {name: "given" for name in self._fixed}
        return {p.spec.name: p.origin for p in discover(self.loop)}

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.specs)

    @property
    def schema(self) -> ParamSchema:
        """``controller``, ``schedule`` and every law's gains (built once per set of laws)."""
        key = self._fixed if self._fixed is not None else discover(self.loop)
        if self._schema is None or self._schema[0] is not key:
            self._schema = (key, self._build_schema())
        return self._schema[1]

    def _build_schema(self) -> ParamSchema:
        choice = Param("controller", str, f"active {self.loop} law: " +
                       "; ".join(f"{s.name} = {s.description}" for s in self.specs.values()), choices=self.names)
        schedule = Param("schedule", list, "scheduled changes of this node's parameters, 'T:name=value[;...]' "
                         "(T in s of simulation time)", item=str)
        schema = ParamSchema((choice, schedule), (_schedule_check,))
        for spec in self.specs.values():
            schema = schema + gains_schema(spec.gains, spec.name)
        return schema

    def gains(self, values: Mapping[str, Any], name: str):
        """The gains dataclass of law ``name`` from the node's parameters ``name.<field>``."""
        return build(self.specs[name].gains, values, name)

    def build(self, values: Mapping[str, Any], ops=SCALAR, name: str | None = None):
        """The law ``name`` (default: the ``controller`` parameter) built from the node's parameters."""
        name = values["controller"] if name is None else name
        if name not in self.specs:
            raise KeyError(f"unknown {self.loop} law {name!r} (known: {', '.join(self.names)})")
        return self.specs[name].build(self.gains(values, name), LawContext(model_from_params(values), ops))

    def build_all(self, values: Mapping[str, Any], ops=SCALAR) -> dict[str, Any]:
        """Every law of the loop, preloaded (a switch then only changes which one runs)."""
        return {name: self.build(values, ops, name) for name in self.specs}


def _schedule_check(values):
    try:
        parse_schedule(values["schedule"])
    except ValueError as err:
        return "schedule", str(err)
    return None


def parse_schedule(entries) -> list[tuple[float, dict[str, Any]]]:
    """Scheduled parameter changes, ``"T:name=value[;name=value]"`` (values parsed as YAML), sorted by T.

    A scenario sets them per node (parameter ``schedule``) so an experiment with a switch at a given
    simulation time is reproducible, in the graph and in the oracle alike."""
    out = []
    for entry in entries:
        time_text, sep, body = entry.partition(":")
        try:
            at = float(time_text)
        except ValueError:
            at = float("nan")
        if not sep or not body or not at >= 0.0:
            raise ValueError(f"schedule entry {entry!r} must look like 'T:name=value' with T >= 0 [s]")
        changes = {}
        for item in body.split(";"):
            name, eq, value = item.partition("=")
            if not eq or not name.strip():
                raise ValueError(f"schedule entry {entry!r}: {item!r} must look like name=value")
            changes[name.strip()] = load_yaml(value)
        out.append((at, changes))
    return sorted(out, key=lambda e: e[0])


class LawSwitcher:
    """The active law of one loop and its runtime changes (ros2_control's switch semantics).

    Every law is preloaded. A change (``request``) is validated against the node's whole schema and
    refused with the rule it breaks, changing nothing; an accepted change waits for the next tick
    boundary (``apply_pending``), where it takes effect atomically: the parameters change, the laws
    whose gains changed get them through ``set_gains`` (which keeps their state where the law allows
    it), and the law that runs next is aligned to the previous output (bumpless). A switch is returned
    as a record the node publishes (and the bag keeps); it lists every change accepted since the last
    boundary (``requests``), so changes merged between two ticks are all recorded. ``request`` may come
    from another thread (the parameter services, quad_common.param_services): a lock keeps it and
    ``apply_pending`` apart."""

    def __init__(self, registry: LawRegistry, schema: ParamSchema, values: Mapping[str, Any], ops=SCALAR,
                 dt: float | None = None):
        self._lock = threading.Lock()
        self.dt = dt  # the loop's sample interval: with it (and scalar ops), a switch is tried first
        self._requested: list[dict[str, Any]] = []
        self.registry = registry
        self.schema = schema
        self.ops = ops
        self.values = dict(values)
        self.laws = registry.build_all(self.values, ops)
        self.active_name = self.values["controller"]
        self.pending: dict[str, Any] | None = None
        schedule = self.values.get("schedule", [])
        self.schedule = parse_schedule(schedule)
        self.history: list[dict] = []

    @property
    def active(self):
        return self.laws[self.active_name]

    def request(self, changes: Mapping[str, Any]) -> dict[str, Any]:
        """Validate a change (on top of any change still pending); raises ParameterError with the rule."""
        with self._lock:
            base = self.values if self.pending is None else self.pending
            self.pending = self.schema.validate_change(base, changes)
            self._requested.append(dict(changes))
            return self.pending

    def due(self, t: float) -> None:
        """Request the scheduled changes whose time has come (call at each tick, before apply_pending)."""
        while self.schedule and self.schedule[0][0] <= t + 1e-12:
            self.request(self.schedule.pop(0)[1])

    def apply_pending(self, tick: int, previous_output=None, inputs=None, align: bool = True) -> dict | None:
        """At a tick boundary: make the pending change effective. Returns the switch record, or None.

        The law that will run next, if it changes or gets new gains, is first tried on a copy (aligned to
        ``previous_output``, one update with ``inputs``; with ``dt``, scalar ops and inputs): if that raises
        or gives a non-finite output the change is refused as a whole (the record says ``refused`` and
        why), and the old law keeps flying with the old values. ``align=False``: the caller aligns the law
        itself (the inner loop does, once the tick's setpoint is known), ``inputs`` are only for the trial."""
        with self._lock:
            if self.pending is None:
                return None
            new, requested = self.pending, self._requested
            self.pending, self._requested = None, []
        old_name = self.active_name
        changed = sorted(k for k in new if new[k] != self.values.get(k))
        target = new["controller"]
        touched = target != old_name or any(k.startswith(target + ".") for k in changed)
        problem = self._trial(target, new, changed, previous_output, inputs) if touched else None
        if problem is not None:
            record = {"tick": tick, "from": old_name, "to": old_name, "changed": [], "requests": requested,
                      "refused": target, "reason": problem}
            self.history.append(record)
            return record
        self.values = new
        for name in self.registry.names:
            if any(k.startswith(name + ".") for k in changed):
                self.laws[name].set_gains(self.registry.gains(new, name))
        self.active_name = target
        if touched and align and previous_output is not None:
            self.active.align(previous_output, inputs)
        record = {"tick": tick, "from": old_name, "to": self.active_name, "changed": changed, "requests": requested}
        self.history.append(record)
        return record

    def _trial(self, name: str, values, changed, previous_output, inputs) -> str | None:
        """What goes wrong when law ``name``, with the new values, takes over (None: nothing; no trial
        without dt or inputs, nor with array ops, whose members may diverge by design)."""
        if self.dt is None or inputs is None or self.ops is not SCALAR:
            return None
        law = copy.deepcopy(self.laws[name])
        try:
            if any(k.startswith(name + ".") for k in changed):
                law.set_gains(self.registry.gains(values, name))
        except Exception as err:  # noqa: BLE001 - a plugin's set_gains may raise anything
            return f"set_gains raised {type(err).__name__}: {err}"
        return trial(law, inputs, self.dt, previous_output)
