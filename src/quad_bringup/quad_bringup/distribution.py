"""Scenario distributions: one YAML file describes a distribution of conditions and a seed; member i is a
set of ordinary ROS parameter values on top of a base scenario, reproducible alone.

    distribution:
      scenario: paper                  # the base scenario: a shipped name or a .yaml file
      seed: 0
      disturbance:
        amplitude: [1.0, 3.0]          # every axis drawn in [1, 3] (m/s^2 for x, y, z; rad/s^2 for the angles)
        frequency_rad_s: {x: [0.4, 1.6], phi: [0.4, 1.6]}   # only these axes; the others keep the scenario's
        phase_rad: [0.0, 6.283185307179586]
      mass_scale: [0.7, 1.3]           # the plant's true mass / nominal (the controllers keep the nominal)
      initial_offset: {position_m: [-0.1, 0.1]}
      trajectories:                    # one is drawn per member, by weight
        - {name: paper, weight: 1}     # the base scenario's own reference
        - name: figure8
          weight: 2
          scenario: figure8            # the reference section of this scenario
          ranges: {lissajous.base_frequency_rad_s: [0.3, 0.6]}   # reference parameters, drawn
        - {name: hover, set: {trajectory.type: waypoints, waypoints.time_s: [0.0, 1.0], ...}}

A range is ``[low, high]`` (uniform) or a number (fixed). A key with axes takes one range for every axis
(each axis drawn on its own) or a mapping axis -> range. :data:`TABLE` is the one place that maps
distribution keys to parameters. Paths in the file (scenarios, ``csv.file``) are relative to it.

Draws are counter-based: the value of key k for member i is a function of (seed, i, k) alone, from a
Philox generator keyed by the seed whose counter starts at (0, i, crc32(k), 0). So member 17 is drawn
without drawing members 0..16, and adding or changing one key's range changes no other key's values.

Validation is strict and happens when the file is loaded: unknown keys, inverted or non-finite ranges,
values a parameter refuses (checked at both ends of each range), and trajectories the vehicle cannot fly
(checked at the lower ends, the middle and the upper ends of their ranges; each member is checked again
when it is built) are errors that name the key.

A key that needs a fresh integer seed per member (a gust's realisation, the sensor noise's) reseeds
that parameter from a draw keyed by the parameter's own name, so several keys sharing one seed (the
noise channels) give it one value, whichever of them the file uses.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from quad_bringup.graph_config import (
    CONFIG_DIR,
    NODE_BY_NAME,
    ParameterLayer,
    RunConfig,
    is_distribution,
    load_run_config,
    resolve_scenario,
    scheme_overrides,
    with_layer,
)
from quad_common.params import ParameterError, dump_parameter_file, flatten, read_parameter_file
from quad_reference.params import REFERENCE_SCHEMA

DISTURBANCE_AXES = ("x", "y", "z", "phi", "theta", "psi")
POSITION_AXES = ("x", "y", "z")
ANGLE_AXES = ("phi", "theta", "psi")


@dataclass(frozen=True)
class Row:
    """One distribution key and the plant parameter it draws.

    ``axes``: the key takes a range per axis (names of the list's ``elements``); ``offset``: the drawn
    value is added to the scenario's; ``reseed``: an integer parameter drawn afresh per member whenever
    the key is used (a gust's realisation, the sensor noise's)."""

    key: str
    param: str | None
    node: str = "plant"
    axes: tuple[str, ...] = ()
    elements: tuple[int, ...] = ()
    offset: bool = False
    reseed: str | None = None


#: Distribution key -> parameter: the one table.
TABLE: tuple[Row, ...] = (
    Row("disturbance.amplitude", "disturbance.amplitude", axes=DISTURBANCE_AXES, elements=tuple(range(6))),
    Row("disturbance.frequency_rad_s", "disturbance.frequency_rad_s", axes=DISTURBANCE_AXES,
        elements=tuple(range(6))),
    Row("disturbance.phase_rad", "disturbance.phase_rad", axes=DISTURBANCE_AXES, elements=tuple(range(6))),
    Row("gust.rms", "gust.rms", axes=DISTURBANCE_AXES, elements=tuple(range(6)), reseed="gust.seed"),
    Row("mass_scale", "uncertainty.mass_scale"),
    Row("inertia_scale", "uncertainty.inertia_scale"),
    Row("drag_scale", "uncertainty.drag_scale"),
    Row("initial_offset.position_m", "initial_state", axes=POSITION_AXES, elements=(0, 1, 2), offset=True),
    Row("initial_offset.velocity_m_s", "initial_state", axes=POSITION_AXES, elements=(3, 4, 5), offset=True),
    Row("initial_offset.attitude_rad", "initial_state", axes=ANGLE_AXES, elements=(6, 7, 8), offset=True),
    Row("initial_offset.rate_rad_s", "initial_state", axes=ANGLE_AXES, elements=(9, 10, 11), offset=True),
    # Sensor noise (quad_plant.params NOISE_CHANNELS): white-noise std per channel, body axes for velocity and rates.
    Row("sensor_noise.position_m", "noise.odometry.position_std_m", axes=POSITION_AXES, elements=(0, 1, 2),
        reseed="noise.seed"),
    Row("sensor_noise.velocity_m_s", "noise.odometry.velocity_std_m_s", axes=POSITION_AXES, elements=(0, 1, 2),
        reseed="noise.seed"),
    Row("sensor_noise.angle_rad", "noise.odometry.attitude_std_rad", axes=ANGLE_AXES, elements=(0, 1, 2),
        reseed="noise.seed"),
    Row("sensor_noise.rate_rad_s", "noise.odometry.rate_std_rad_s", axes=ANGLE_AXES, elements=(0, 1, 2),
        reseed="noise.seed"),
    Row("sensor_noise.imu_orientation_rad", "noise.imu.orientation_std_rad", axes=ANGLE_AXES, elements=(0, 1, 2),
        reseed="noise.seed"),
    Row("sensor_noise.imu_angular_velocity_rad_s", "noise.imu.angular_velocity_std_rad_s", axes=ANGLE_AXES,
        elements=(0, 1, 2), reseed="noise.seed"),
    Row("sensor_noise.imu_specific_force_m_s2", "noise.imu.linear_acceleration_std_m_s2", axes=POSITION_AXES,
        elements=(0, 1, 2), reseed="noise.seed"),
)
ROW_BY_KEY = {r.key: r for r in TABLE}
TOP_KEYS = ("scenario", "seed", "description", "trajectories")
TRAJECTORY_KEYS = ("name", "weight", "scenario", "set", "ranges")
MAX_SEED = 2**64 - 1
TRAJECTORY_DRAW = "trajectories"  # the key of the draw that picks a member's trajectory


class DistributionError(ParameterError):
    """A distribution file breaks a rule: names the file and the key."""

    def __init__(self, key: str, rule: str, source: str):
        self.param, self.rule, self.node, self.source = key, rule, None, source
        ValueError.__init__(self, f"file {source}: key '{key}': {rule}")


Range = tuple[float, float]


@dataclass(frozen=True)
class TrajectoryChoice:
    name: str
    weight: float
    fixed: dict[str, Any]  # reference parameters: the entry's scenario section, then its ``set``
    ranges: dict[str, Any]  # reference parameter -> Range (float) or tuple of Range (list, per element)


@dataclass
class Distribution:
    """A loaded, validated distribution file (:func:`load_distribution`)."""

    source: str
    scenario: str  # the base scenario (a shipped name or an absolute path)
    seed: int
    draws: dict[str, dict[str, Range]]  # row key -> axis (or "") -> range
    trajectories: tuple[TrajectoryChoice, ...]
    description: str = ""
    _base: RunConfig | None = field(default=None, repr=False)

    def base_config(self) -> RunConfig:
        """The base scenario's configuration (no scheme, no overrides): what members are drawn around."""
        if self._base is None:
            self._base = load_run_config(self.scenario)
        return self._base

    def member_values(self, member: int, base: RunConfig | None = None) -> dict[str, dict[str, Any]]:
        """Member ``member``'s parameter values: node -> {parameter: value}, every value it changes."""
        if isinstance(member, bool) or not isinstance(member, int) or not 0 <= member < 2**63:
            raise DistributionError("<member>", f"a member is an integer in [0, 2^63), got {member!r}", self.source)
        base = self.base_config() if base is None else base
        plant = base.node("plant")
        changes: dict[str, Any] = {}
        for key, ranges in self.draws.items():
            row = ROW_BY_KEY[key]
            u = uniforms(self.seed, member, key, max(len(row.axes), 1))
            if not row.axes:
                changes[row.param] = _scaled(ranges[""], u[0])
            else:
                values = list(changes.get(row.param, plant[row.param]))
                for i, (axis, element) in enumerate(zip(row.axes, row.elements)):
                    if axis in ranges:
                        drawn = _scaled(ranges[axis], u[i])
                        values[element] = values[element] + drawn if row.offset else drawn
                changes[row.param] = values
            if row.reseed:
                changes[row.reseed] = int(uniforms(self.seed, member, row.reseed, 1)[0] * 2**31)
        out = {"plant": changes} if changes else {}
        reference = self.trajectory_values(self.trajectory_of(member), member)
        if reference:
            out["reference"] = reference
        return out

    def member_layer(self, member: int, base: RunConfig | None = None) -> ParameterLayer:
        return ParameterLayer(f"{self.source} (member {member})", self.member_values(member, base))

    def member_config(self, member: int, base: RunConfig | None = None) -> RunConfig:
        """The member on top of ``base`` (default: the base scenario), validated."""
        base = self.base_config() if base is None else base
        return with_layer(base, self.member_layer(member, self.base_config()))

    def trajectory_of(self, member: int) -> TrajectoryChoice:
        weights = np.array([t.weight for t in self.trajectories])
        u = uniforms(self.seed, member, TRAJECTORY_DRAW, 1)[0]
        index = int(np.searchsorted(np.cumsum(weights) / weights.sum(), u, side="right"))
        return self.trajectories[min(index, len(self.trajectories) - 1)]

    def trajectory_values(self, choice: TrajectoryChoice, member: int | None = None, at: float | None = None):
        """The reference parameters of ``choice``: drawn for ``member``, or all ranges at the fraction
        ``at`` (0: lower ends, 1: upper ends) for validation."""
        values = dict(choice.fixed)
        for name, spec in choice.ranges.items():
            count = len(spec) if isinstance(spec, list) else 1
            u = (uniforms(self.seed, member, f"{TRAJECTORY_DRAW}.{choice.name}.{name}", count) if at is None
                 else np.full(count, at))
            values[name] = ([_scaled(r, ui) for r, ui in zip(spec, u)] if isinstance(spec, list)
                            else _scaled(spec, u[0]))
        return values

    def member_scenario(self, member: int) -> str:
        """Member ``member`` as a complete scenario file (the base scenario's sections with the member's
        values on top): ``quad run --scenario`` of it flies the member."""
        path = resolve_scenario(self.scenario)
        sections = read_parameter_file(path) if path is not None else {}
        for node, values in self.member_values(member).items():
            sections.setdefault(node, {}).update(values)
        head = (f"# Member {member} of the scenario distribution {self.source} (seed {self.seed}, trajectory "
                f"{self.trajectory_of(member).name}), on top of the scenario {self.scenario}.\n")
        return head + dump_parameter_file(sections)


def uniforms(seed: int, member: int, key: str, count: int) -> np.ndarray:
    """``count`` uniforms on [0, 1) for (seed, member, key): Philox keyed by the seed, its counter starting
    at (0, member, crc32(key), 0). Counter words 1 and 2 never change while a member draws fewer than 2^64
    values, so (member, key) pairs never share a counter."""
    generator = np.random.Generator(np.random.Philox(
        key=np.array([seed & 0xFFFFFFFFFFFFFFFF, 0], dtype=np.uint64),
        counter=np.array([0, member, zlib.crc32(key.encode()), 0], dtype=np.uint64)))
    return generator.random(count)


def _scaled(r: Range, u: float) -> float:
    lo, hi = r
    return float(lo + (hi - lo) * u) if hi != lo else float(lo)


# --- loading and validation ----------------------------------------------------------------------------


def load_distribution(path: str | Path) -> Distribution:
    """Read and validate a distribution file. Raises DistributionError naming the key."""
    path = Path(path)
    source = str(path)

    def fail(key, rule):
        raise DistributionError(key, rule, source)

    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        fail("<file>", f"cannot be read: {err.strerror}")
    except UnicodeDecodeError as err:
        fail("<file>", f"is not text (UTF-8): {err.reason}")
    except yaml.YAMLError as err:
        fail("<file>", f"is not valid YAML: {err}")
    if not isinstance(data, Mapping) or set(data) != {"distribution"} or not isinstance(data["distribution"], Mapping):
        fail("<file>", "must hold one mapping, 'distribution: {...}'")
    body = dict(data["distribution"])
    here = path.resolve().parent

    seed = body.pop("seed", None)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        fail("distribution.seed", f"must be an integer in [0, 2^64 - 1], got {seed!r}")
    scenario = _relative_scenario(body.pop("scenario", "paper"), here, "distribution.scenario", fail)
    description = body.pop("description", "")
    if not isinstance(description, str):
        fail("distribution.description", f"must be a string, got {description!r}")
    trajectories = body.pop("trajectories", None)
    draws = _parse_rows(body, "", fail)
    try:
        base = load_run_config(scenario)
    except ParameterError as err:
        fail("distribution.scenario", str(err))
    for key, ranges in draws.items():
        _check_row(ROW_BY_KEY[key], ranges, base, fail)
    choices = _parse_trajectories(trajectories, here, fail)
    dist = Distribution(source, scenario, seed, draws, choices, description, base)
    for i, choice in enumerate(choices):
        for label, at in (("the lower ends of its ranges", 0.0), ("the middle of its ranges", 0.5),
                          ("the upper ends of its ranges", 1.0)):
            try:
                with_layer(base, ParameterLayer(source, {"reference": dist.trajectory_values(choice, at=at)}))
            except ParameterError as err:
                where = label if choice.ranges else "its values"
                fail(f"distribution.trajectories[{i}]", f"({choice.name}) at {where}: {err}")
            if not choice.ranges:
                break
    return dist


def load_member_config(scenario: str | None, member: int, overrides: list[str] = (), config_dir: Path = CONFIG_DIR,
                       scheme: str | None = None, *, layers: tuple[ParameterLayer, ...] = ()) -> RunConfig:
    """Member ``member`` of the scenario distribution ``scenario`` (its base scenario, then the member as a
    layer, then ``layers``, the scheme's presets and overrides), validated as
    graph_config.load_run_config validates a scenario."""
    scenario_path = resolve_scenario(scenario)
    if scenario_path is None or not is_distribution(scenario_path):
        raise ParameterError("<scenario>", f"a member (--member {member}) needs a scenario distribution, "
                             f"and {scenario!r} is not one")
    dist = load_distribution(scenario_path)
    return load_run_config(dist.scenario, [*scheme_overrides(scheme), *overrides], config_dir,
                           layers=(dist.member_layer(member), *layers))


def _relative_scenario(value, here: Path, key: str, fail) -> str:
    if not isinstance(value, str) or not value:
        fail(key, f"must be a shipped scenario name or a .yaml file, got {value!r}")
    if Path(value).suffix in (".yaml", ".yml"):
        value = str((here / value).resolve())
    try:
        resolve_scenario(value)
    except ParameterError as err:
        fail(key, err.rule)
    return value


def _parse_rows(body: Mapping, prefix: str, fail) -> dict[str, dict[str, Range]]:
    """Walk the mapping along the table's keys; every key must lead to a row."""
    out: dict[str, dict[str, Range]] = {}
    for name, value in body.items():
        key = f"{prefix}{name}"
        if key in ROW_BY_KEY:
            out[key] = _parse_row(ROW_BY_KEY[key], value, fail)
        elif isinstance(value, Mapping) and any(r.startswith(key + ".") for r in ROW_BY_KEY):
            out.update(_parse_rows(value, key + ".", fail))
        else:
            here = sorted({r[len(prefix):].split(".")[0] for r in ROW_BY_KEY if r.startswith(prefix)}
                          | (set(TOP_KEYS) if not prefix else set()))
            fail(f"distribution.{key}", f"unknown key (known here: {', '.join(here)})")
    return out


def _parse_range(value, key: str, fail) -> Range:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value, value]
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
        fail(key, f"must be a range [low, high] or a number, got {value!r}")
    lo, hi = float(value[0]), float(value[1])
    if not (math.isfinite(lo) and math.isfinite(hi)):
        fail(key, f"must be finite, got {value!r}")
    if lo > hi:
        fail(key, f"range [{value[0]!r}, {value[1]!r}] is inverted (low > high)")
    return lo, hi


def _parse_row(row: Row, value, fail) -> dict[str, Range]:
    key = f"distribution.{row.key}"
    if not row.axes:
        return {"": _parse_range(value, key, fail)}
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(row.axes))
        if unknown:
            fail(f"{key}.{unknown[0]}", f"unknown axis (axes: {', '.join(row.axes)})")
        return {axis: _parse_range(v, f"{key}.{axis}", fail) for axis, v in value.items()}
    r = _parse_range(value, key, fail)
    return dict.fromkeys(row.axes, r)


def _check_row(row: Row, ranges: dict[str, Range], base: RunConfig, fail) -> None:
    """Both ends of every range must be values the parameter accepts (offsets: the result)."""
    param = NODE_BY_NAME[row.node].full_schema.get(row.param)
    current = base.node(row.node)[row.param]
    for axis, (lo, hi) in ranges.items():
        for end in (lo, hi):
            if row.axes:
                value = list(current)
                element = row.elements[row.axes.index(axis)]
                value[element] = value[element] + end if row.offset else end
            else:
                value = end
            try:
                param.check(value)
            except ParameterError as err:
                fail(f"distribution.{row.key}" + (f".{axis}" if row.axes else ""),
                     f"{end!r} is refused by {row.node}.{row.param}: {err.rule}")


def _parse_trajectories(entries, here: Path, fail) -> tuple[TrajectoryChoice, ...]:
    if entries is None:
        return (TrajectoryChoice("scenario", 1.0, {}, {}),)  # the base scenario's own reference
    if not isinstance(entries, list) or not entries:
        fail("distribution.trajectories", "must be a non-empty list of {name, weight, scenario, set, ranges}")
    out, names = [], set()
    for i, entry in enumerate(entries):
        key = f"distribution.trajectories[{i}]"
        if not isinstance(entry, Mapping):
            fail(key, f"must be a mapping, got {entry!r}")
        unknown = sorted(set(entry) - set(TRAJECTORY_KEYS))
        if unknown:
            fail(f"{key}.{unknown[0]}", f"unknown key (known: {', '.join(TRAJECTORY_KEYS)})")
        name = entry.get("name")
        if not isinstance(name, str) or not name or name in names:
            fail(f"{key}.name", f"must be a unique, non-empty string, got {name!r}")
        names.add(name)
        weight = entry.get("weight", 1.0)
        if (isinstance(weight, bool) or not isinstance(weight, (int, float))
                or not (math.isfinite(weight) and weight > 0)):
            fail(f"{key}.weight", f"must be a number > 0, got {weight!r}")
        fixed: dict[str, Any] = {}
        if "scenario" in entry:
            scenario = _relative_scenario(entry["scenario"], here, f"{key}.scenario", fail)
            fixed.update(read_parameter_file(resolve_scenario(scenario)).get("reference", {}))
        for part in ("set", "ranges"):
            if part in entry and not isinstance(entry[part], Mapping):
                fail(f"{key}.{part}", f"must be a mapping of reference parameters, got {entry[part]!r}")
        fixed.update(flatten(entry.get("set", {})))
        ranges = _parse_trajectory_ranges(entry, key, fail)
        for name_ in fixed:
            if name_ not in REFERENCE_SCHEMA.names:
                fail(f"{key}.set.{name_}", "is not a parameter of the reference node")
        if fixed.get("csv.file"):
            fixed["csv.file"] = str((here / fixed["csv.file"]).resolve())
        out.append(TrajectoryChoice(name, float(weight), fixed, ranges))
    return tuple(out)


def _parse_trajectory_ranges(entry: Mapping, key: str, fail) -> dict:
    """The ``ranges`` of one trajectory entry: reference parameters (numbers, lists of numbers) to draw."""
    ranges = {}
    for name_, spec in flatten(entry.get("ranges", {})).items():
        pkey = f"{key}.ranges.{name_}"
        if name_ not in REFERENCE_SCHEMA.names:
            fail(pkey, "is not a parameter of the reference node")
        kind = REFERENCE_SCHEMA.get(name_).kind
        if kind is float:
            ranges[name_] = _parse_range(spec, pkey, fail)
        elif kind is list and isinstance(spec, list):
            ranges[name_] = [_parse_range(s, f"{pkey}[{j}]", fail) for j, s in enumerate(spec)]
        else:
            fail(pkey, "only number and list-of-number parameters can be drawn")
    return ranges


# --- quad distribution ---------------------------------------------------------------------------------


def cmd_distribution(args) -> int:
    import sys
    from collections import Counter

    try:
        dist = load_distribution(args.file)
        if args.action == "member":
            sys.stdout.write(dist.member_scenario(args.index))
            return 0
        counts = Counter(dist.trajectory_of(m).name for m in range(args.members))
        print(f"{dist.source}: valid; base scenario {dist.scenario}, seed {dist.seed}"
              + (f": {dist.description}" if dist.description else ""))
        for key, ranges in dist.draws.items():
            row = ROW_BY_KEY[key]
            shown = ", ".join(f"{a or row.param}: [{lo:g}, {hi:g}]" for a, (lo, hi) in ranges.items())
            print(f"  {key} -> {row.node}.{row.param}{' (offset)' if row.offset else ''}: {shown}")
        for choice in dist.trajectories:
            print(f"  trajectory {choice.name}: weight {choice.weight:g}, {counts[choice.name]} of the first "
                  f"{args.members} members" + (f"; drawn: {', '.join(choice.ranges)}" if choice.ranges else ""))
    except ParameterError as err:
        print(f"quad: error: {err}", file=sys.stderr)
        return 2
    return 0


def add_commands(subparsers) -> None:
    """Register ``distribution`` on ``quad``'s subparsers."""
    p = subparsers.add_parser("distribution", help="scenario distributions: check one, or write a member as a scenario")
    sub = p.add_subparsers(dest="action", required=True)
    check = sub.add_parser("check", help="validate a distribution file and summarise it")
    check.add_argument("file", help="the distribution YAML file")
    check.add_argument("--members", type=int, default=100, help="count trajectories over this many members")
    member = sub.add_parser("member", help="print member N as a scenario file (quad run --scenario FILE flies it)")
    member.add_argument("file", help="the distribution YAML file")
    member.add_argument("index", type=int, help="the member, an integer >= 0")
    p.set_defaults(handler=cmd_distribution)
