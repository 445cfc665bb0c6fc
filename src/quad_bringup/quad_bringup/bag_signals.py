"""A recorded run as a signal log: the same named arrays the in-process simulator produces.

Each tick's values are rebuilt from the bag with the same conversions the nodes apply, so metrics of a
graph run and of the oracle are computed by one function on identical data. The state is the true one:
/quad/ground_truth when the bag has it (a run with sensor noise, whose /quad/odom is the measurement),
else /quad/odom. The rotor speeds w1..w4 of tick k come from /quad/rotor_speeds stamped t_k+1 (the end
of the tick's interval); a bag without rotor telemetry (recorded before it existed) gives NaN there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quad_bringup.bag import read_messages
from quad_bringup.metrics import ROTOR_SIGNALS, SIGNALS
from quad_common import messages
from quad_common.frames import odometry_to_state, wrench_to_inputs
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

NEEDED = (ODOM, REFERENCE, ACCEL_Z, ACCEL_XY, DISTURBANCE_ESTIMATE, ATTITUDE_SETPOINT, WRENCH, DISTURBANCE)
OPTIONAL = (GROUND_TRUTH, ROTOR_SPEEDS)  # read when the bag has them
_NO_ROTORS = (float("nan"),) * len(ROTOR_SIGNALS)


class IncompleteBag(ValueError):
    """The bag lacks a topic or a tick that a signal log needs."""


def signal_log(bag_dir: str | Path, timing: Timing, plant_arm_length: float, ticks: int | None = None,
               hold_missing: bool = False, bounds=None, undecodable: dict[str, int] | None = None) -> dict:
    """Arrays over ticks 0..ticks-1 (default: every tick that has a state and a command).

    A lockstep run has every message of every tick, and a gap is an error (IncompleteBag). In a
    real-time run nodes skip ticks; ``hold_missing`` then holds each signal's last value (as the
    plant holds the last command) and leaves out the ticks before every signal has a first value.

    With ``bounds`` (quad_common.validation.Bounds), a message the nodes would reject as implausible is
    skipped and, as in the nodes' tick gates, the first plausible message of a tick is the one used: a
    bag that recorded injected or foreign messages still gives the signals the graph flew with. A message
    that does not decode at all is skipped too (the nodes reject it as well) and counted per topic in
    ``undecodable`` when given; without ``bounds`` it raises bag.UndecodableMessage."""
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
    odom, wrench = by_topic[ODOM.name], by_topic[WRENCH.name]
    if ticks is None:
        ticks = max(odom, default=-1) + 1 if hold_missing else 0
        while not hold_missing and ticks in odom and ticks in wrench:
            ticks += 1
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
