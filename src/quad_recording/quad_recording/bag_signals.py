"""A recorded run as a signal log: the same named arrays the in-process simulator produces.

Each tick's values are rebuilt from the bag with the same conversions the nodes apply, so metrics of a
graph run and of the oracle are computed by one function on identical data. The state is the true one:
/quad/ground_truth when the bag has it (a run with sensor noise, whose /quad/odom is the measurement),
else /quad/odom. The rotor speeds w1..w4 of tick k come from /quad/rotor_speeds stamped t_k+1 (the end
of the tick's interval); a bag without rotor telemetry (recorded before it existed) gives NaN there.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quad_common import messages
from quad_common.frames import odometry_to_state, wrench_to_inputs
from quad_common.metrics import ROTOR_SIGNALS, SIGNALS
from quad_common.shared_params import Timing
from quad_common.topics import (
    ACCEL_XY,
    ACCEL_Z,
    ATTITUDE_SETPOINT,
    DISTURBANCE,
    DISTURBANCE_ESTIMATE,
    GROUND_TRUTH,
    ODOM,
    REFERENCE,
    ROTOR_SPEEDS,
    WRENCH,
)
from quad_recording.bag import read_messages
from quad_recording.bag_info import bag_info
from quad_recording.bag_tools import (
    BagRef,
    _check_types,
    _log_times,
    _node_values,
    _reader_errors,
    _run_params,
    resolve_bag,
)
from quad_recording.mcap_files import BagError
from quad_recording.run_files import read_json

NEEDED = (ODOM, REFERENCE, ACCEL_Z, ACCEL_XY, DISTURBANCE_ESTIMATE, ATTITUDE_SETPOINT, WRENCH, DISTURBANCE)
OPTIONAL = (GROUND_TRUTH, ROTOR_SPEEDS)  # read when the bag has them
_NO_ROTORS = (float("nan"),) * len(ROTOR_SIGNALS)


class IncompleteBag(ValueError):
    """The bag lacks a topic or a tick that a signal log needs."""


def _messages_by_tick(bag_dir, timing: Timing, bounds, undecodable: dict[str, int] | None) -> dict[str, dict]:
    """topic -> tick -> message of the topics the signal log reads: with ``bounds``, the first plausible
    message of each tick (implausible and undecodable ones skipped, the latter counted in ``undecodable``)."""
    from quad_common.validation import TOPIC_FIELDS, MessageCheck

    read = NEEDED + OPTIONAL
    checks = {} if bounds is None else {t.name: MessageCheck(t.name, bounds).check for t in read
                                        if t.name in TOPIC_FIELDS}
    by_topic: dict[str, dict[int, object]] = {t.name: {} for t in read}
    if bounds is None:
        undecodable = None
    elif undecodable is None:
        undecodable = {}
    for topic, _, msg in read_messages(bag_dir, [t.name for t in read], undecodable):
        tick = timing.tick_of_ns(messages.stamp_ns(msg.header.stamp))
        if topic in checks:
            if tick in by_topic[topic] or checks[topic](msg) is not None:
                continue
        by_topic[topic][tick] = msg
    return by_topic


def _ticks_recorded(odom: dict, wrench: dict, hold_missing: bool) -> int:
    """The ticks a signal log covers by default: every tick with a state and a command (lockstep), or up to
    the last state (held)."""
    if hold_missing:
        return max(odom, default=-1) + 1
    ticks = 0
    while ticks in odom and ticks in wrench:
        ticks += 1
    return ticks


def signal_log(bag_dir: str | Path, timing: Timing, plant_arm_length: float, ticks: int | None = None,
               hold_missing: bool = False, bounds=None, undecodable: dict[str, int] | None = None,
               drop_unrecorded: bool = False, realtime: bool = False) -> dict:
    """Arrays over ticks 0..ticks-1 (default: every tick that has a state and a command).

    A lockstep run has every message of every tick, and a gap is an error (IncompleteBag). In a
    real-time run nodes skip ticks; ``hold_missing`` then holds each signal's last value (as the
    plant holds the last command) and leaves out the ticks before every signal has a first value.
    ``drop_unrecorded`` (with ``hold_missing``) also leaves out every tick whose state, attitude setpoint or
    reference the bag lacks: a lockstep run whose recorder missed messages (stopped, starved) flew those
    ticks, and a held value would make up an error the vehicle never had (measured: a recorder stopped
    for 5 s held the state of t = 1.0 s against a reference that went on, a 0.29 m "error" at t = 2 s).
    In a ``realtime`` run only a missing state leaves a tick out: the plant publishes every tick, the
    other nodes may skip one (and what they last sent is what the vehicle flew).

    With ``bounds`` (quad_common.validation.Bounds), a message the nodes would reject as implausible is
    skipped and, as in the nodes' tick gates, the first plausible message of a tick is the one used: a
    bag that recorded injected or foreign messages still gives the signals the graph flew with. A message
    that does not decode at all is skipped too (the nodes reject it as well) and counted per topic in
    ``undecodable`` when given; without ``bounds`` it raises bag.UndecodableMessage."""
    by_topic = _messages_by_tick(bag_dir, timing, bounds, undecodable)
    odom, wrench = by_topic[ODOM.name], by_topic[WRENCH.name]
    if ticks is None:
        ticks = _ticks_recorded(odom, wrench, hold_missing)
    truth, rotors = by_topic[GROUND_TRUTH.name], by_topic[ROTOR_SPEEDS.name]
    held: dict[str, object] = {}
    reference_tick = 0
    rows = []
    speeds = _NO_ROTORS
    for k in range(ticks):
        for topic in NEEDED:
            msg = by_topic[topic.name].get(k)
            if msg is not None:
                held[topic.name] = msg
                if topic is REFERENCE:
                    reference_tick = k
            elif not hold_missing and topic not in (REFERENCE, ACCEL_Z, ACCEL_XY):  # outer topics are held
                raise IncompleteBag(f"bag {bag_dir} has no {topic.name} message for tick {k}")
        if len(held) < len(NEEDED):
            if hold_missing:
                continue
            missing = sorted({t.name for t in NEEDED} - set(held))
            raise IncompleteBag(f"bag {bag_dir} has no {', '.join(missing)} message by tick {k}")
        if truth:  # a run with sensor noise: /quad/odom is the measurement
            if k in truth:
                held[GROUND_TRUTH.name] = truth[k]
            elif not hold_missing:
                raise IncompleteBag(f"bag {bag_dir} has no {GROUND_TRUTH.name} message for tick {k}")
        state = odometry_to_state(messages.odometry_fields(held.get(GROUND_TRUTH.name, held[ODOM.name])))
        rotor_msg = rotors.get(k + 1)
        if rotor_msg is not None:
            speeds = tuple(rotor_msg.velocity[:len(ROTOR_SIGNALS)])
        elif not hold_missing:
            speeds = _NO_ROTORS
        reference = held[REFERENCE.name]
        if drop_unrecorded and not _recorded(k, by_topic, truth, k - reference_tick < len(reference.points),
                                             realtime):
            continue
        ref = messages.reference_point(reference, min(k - reference_tick, len(reference.points) - 1))
        setpoint = held[ATTITUDE_SETPOINT.name].vector
        command = wrench_to_inputs(plant_arm_length, messages.wrench_fields(held[WRENCH.name]))
        estimate = held[DISTURBANCE_ESTIMATE.name].vector
        dist = held[DISTURBANCE.name].wrench
        vxy, vz = held[ACCEL_XY.name].accel.linear, held[ACCEL_Z.name].accel.linear
        rows.append((timing.tick_time(k), *state, *ref[:4], *ref[4:8], *ref[8:12], setpoint.x, setpoint.y,
                     vxy.x, vxy.y, vz.z, *command, estimate.x, estimate.y, estimate.z,
                     dist.force.x, dist.force.y, dist.force.z, dist.torque.x, dist.torque.y, dist.torque.z, *speeds))
    columns = np.array(rows, dtype=float).T if rows else np.zeros((len(SIGNALS), 0))
    return {name: columns[i] for i, name in enumerate(SIGNALS)}


def _recorded(k: int, by_topic: dict, truth: dict, reference_covers: bool, realtime: bool) -> bool:
    """Whether the bag has tick k's own state and (lockstep) attitude setpoint and reference, not held ones."""
    if k not in (truth if truth else by_topic[ODOM.name]):
        return False
    return realtime or (reference_covers and k in by_topic[ATTITUDE_SETPOINT.name])


# -- The signal log of a bag -------------------------------------------------------------------------

@dataclass
class RunContext:
    """What turning a bag into a signal log needs, and where it came from."""

    ref: BagRef
    timing: Any  # quad_common.shared_params.Timing
    arm_length: float
    realtime: bool
    source: str
    params: dict | None = None
    metrics: dict | None = None
    info: dict | None = None
    plant_ticks: int | None = None  # ticks the plant ran (nodes/plant.json or metrics.json)

    @property
    def label(self) -> str:
        return self.ref.name

    def meta(self) -> dict:
        run = (self.info or {}).get("run") or {}
        return {"bag": str(self.ref.reader_path), "run_dir": str(self.ref.run_dir) if self.ref.run_dir else None,
                "scenario": run.get("scenario"), "scheme": run.get("scheme"),
                "inner_rate_hz": self.timing.inner_rate_hz, "outer_rate_hz": self.timing.outer_rate_hz,
                "arm_length_m": self.arm_length, "mode": "realtime" if self.realtime else "lockstep",
                "parameters_from": self.source}


def run_context(path: str | Path, info: dict | None = None) -> RunContext:
    """Timing and arm length for a bag: the run's params.yaml, else inferred (see the module doc)."""
    from quad_common.shared_params import Timing, timing_from_params

    ref = resolve_bag(path)
    info = info or bag_info(path)
    params = _run_params(ref.run_dir)
    metrics = read_json(ref.run_dir / "metrics.json") if ref.run_dir else None
    if params and ("plant" in params or "/**" in params):
        values = _node_values(params, "plant")
        try:
            timing = timing_from_params(values)
            arm = float(values["model.arm_length"])
        except KeyError as err:
            raise BagError(f"{ref.run_dir / 'params.yaml'} lacks {err.args[0]}") from None
        realtime = values.get("graph.mode") == "realtime"
        plant = read_json(ref.run_dir / "nodes" / "plant.json") or {}
        plant_ticks = plant.get("ticks") or (metrics or {}).get("ticks") or None
        return RunContext(ref, timing, arm, realtime, f"{ref.run_dir / 'params.yaml'}", params, metrics, info,
                          int(plant_ticks) if plant_ticks else None)
    # A bare bag: the tick rate from the odometry stamps, the outer rate from the reference's.
    names = {t["name"] for t in info["topics"]}
    stamp_topics = [t for t in ("/quad/odom", "/clock", "/quad/reference") if t in names]
    times = _log_times(ref, stamp_topics)
    inner_source = next((t for t in ("/quad/odom", "/clock") if len(times.get(t, [])) > 1), None)
    if inner_source is None:
        raise BagError(f"{ref.given}: cannot infer the tick rate (no /quad/odom or /clock with two messages) "
                       f"and no params.yaml beside the bag")
    inner = _rate(times[inner_source])
    outer = _rate(times["/quad/reference"]) if len(times.get("/quad/reference", [])) > 1 else inner
    arm, arm_source = _default_arm_length()
    source = f"inferred: tick rate from {inner_source} stamps, outer rate from /quad/reference; {arm_source}"
    return RunContext(ref, Timing(inner, outer), arm, False, source, None, metrics, info)


def _rate(log_times: list[int]) -> float:
    dt = float(np.median(np.diff(np.asarray(sorted(log_times), dtype=np.int64))))
    if dt <= 0:
        raise BagError("cannot infer a rate: repeated stamps")
    rate = 1e9 / dt
    return float(round(rate, 6))


def _default_arm_length() -> tuple[float, str]:
    # The one upward reference of quad_recording: the shipped default lives in quad_bringup's config files.
    # Imported here, when a bare bag (no params.yaml beside it) needs it, not by the module.
    from quad_bringup.graph_config import COMMON_FILE, CONFIG_DIR
    from quad_common.params import ParameterError, read_parameter_file

    path = CONFIG_DIR / COMMON_FILE
    try:
        return float(read_parameter_file(path)["/**"]["model.arm_length"]), f"arm length from {path}"
    except (ParameterError, KeyError):
        return 0.25, "arm length 0.25 m (the paper's; config/common.yaml unreadable)"


def _complete_ticks(ref: BagRef, timing) -> int:
    """The number of leading ticks for which every tick-rate topic of the signal log has a message."""
    from quad_common.topics import ACCEL_XY, ACCEL_Z, REFERENCE

    times = _log_times(ref, [t.name for t in NEEDED])
    ticks = None
    for topic in NEEDED:
        have = {timing.tick_of_ns(ns) for ns in times[topic.name]}
        if topic in (REFERENCE, ACCEL_Z, ACCEL_XY):
            if 0 not in have:
                return 0
            continue
        k = 0
        while k in have:
            k += 1
        ticks = k if ticks is None else min(ticks, k)
    return ticks or 0


def load_signals(path: str | Path, context: RunContext | None = None) -> tuple[dict, RunContext]:
    """The signal log of a recorded run (bag_signals.signal_log) and the context it was built with.

    Lockstep runs: every tick from 0 up to the first one that misses a tick-rate message (a recovered
    bag ends where its data ends), and no more than the plant ticked (its ``nodes/plant.json``): the
    attitude controller may answer the final odometry with a command the plant never applied, and
    metrics.json leaves that tick out too. Real-time runs hold missing values, as the metrics of
    ``quad run --realtime`` do.

    Raises:
        BagError: a needed topic is missing or has another type, no complete tick, unreadable data.
    """

    context = context or run_context(path)
    ref, info = context.ref, context.info
    names = {t["name"]: t for t in info["topics"]}
    missing = [t.name for t in NEEDED if t.name not in names or names[t.name]["count"] == 0]
    if missing:
        raise BagError(f"{ref.given}: no signal log: the bag has no messages on {', '.join(missing)}")
    _check_types(ref, [names[t.name] for t in NEEDED])
    try:
        if context.realtime:
            log = signal_log(ref.reader_path, context.timing, context.arm_length, hold_missing=True)
        else:
            ticks = _complete_ticks(ref, context.timing)
            if ticks == 0:
                raise BagError(f"{ref.given}: no signal log: not one tick with every signal")
            if context.plant_ticks:  # as metrics.json: a command computed after the last tick is not one
                ticks = min(ticks, context.plant_ticks)
            log = signal_log(ref.reader_path, context.timing, context.arm_length, ticks=ticks)
    except BagError:
        raise
    except IncompleteBag as err:
        raise BagError(f"{ref.given}: no signal log: {err}") from None
    except _reader_errors() as err:
        raise BagError(f"cannot read {ref.given}: {type(err).__name__}: {err} (corrupt file?)") from None
    return log, context
