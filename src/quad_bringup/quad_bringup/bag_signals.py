"""A recorded run as a signal log: the same named arrays the in-process simulator produces.

Each tick's values are rebuilt from the bag with the same conversions the nodes apply, so metrics of a
graph run and of the oracle are computed by one function on identical data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quad_bringup.bag import read_messages
from quad_bringup.metrics import SIGNALS
from quad_common import messages
from quad_common.frames import odometry_to_state, wrench_to_inputs
from quad_common.shared_params import Timing
from quad_common.topics import (
    ACCEL_XY,
    ACCEL_Z,
    ATTITUDE_SETPOINT,
    DISTURBANCE,
    DISTURBANCE_ESTIMATE,
    ODOM,
    REFERENCE,
    WRENCH,
)

NEEDED = (ODOM, REFERENCE, ACCEL_Z, ACCEL_XY, DISTURBANCE_ESTIMATE, ATTITUDE_SETPOINT, WRENCH, DISTURBANCE)


class IncompleteBag(ValueError):
    """The bag lacks a topic or a tick that a signal log needs."""


def signal_log(bag_dir: str | Path, timing: Timing, plant_arm_length: float, ticks: int | None = None) -> dict:
    """Arrays over ticks 0..ticks-1 (default: every tick that has a command and a state)."""
    by_topic: dict[str, dict[int, object]] = {t.name: {} for t in NEEDED}
    for topic, _, msg in read_messages(bag_dir, [t.name for t in NEEDED]):
        tick = timing.tick_of_ns(messages.stamp_ns(msg.header.stamp))
        by_topic[topic][tick] = msg
    odom, wrench = by_topic[ODOM.name], by_topic[WRENCH.name]
    if ticks is None:
        ticks = 0
        while ticks in odom and ticks in wrench:
            ticks += 1
    rows = []
    reference = accel_z = accel_xy = None
    reference_tick = 0
    for k in range(ticks):
        try:
            if k in by_topic[REFERENCE.name]:
                reference, reference_tick = by_topic[REFERENCE.name][k], k
            accel_z = by_topic[ACCEL_Z.name].get(k, accel_z)
            accel_xy = by_topic[ACCEL_XY.name].get(k, accel_xy)
            state = odometry_to_state(messages.odometry_fields(odom[k]))
            ref = messages.reference_point(reference, k - reference_tick)
            setpoint = by_topic[ATTITUDE_SETPOINT.name][k].vector
            command = wrench_to_inputs(plant_arm_length, messages.wrench_fields(wrench[k]))
            estimate = by_topic[DISTURBANCE_ESTIMATE.name][k].vector
            dist = by_topic[DISTURBANCE.name][k].wrench
        except (KeyError, AttributeError, IndexError) as err:
            raise IncompleteBag(f"bag {bag_dir} has no complete record of tick {k} ({err!r})") from None
        vxy, vz = accel_xy.accel.linear, accel_z.accel.linear
        rows.append((timing.tick_time(k), *state, *ref[:4], *ref[4:8], *ref[8:12], setpoint.x, setpoint.y,
                     vxy.x, vxy.y, vz.z, *command, estimate.x, estimate.y, estimate.z,
                     dist.force.x, dist.force.y, dist.force.z, dist.torque.x, dist.torque.y, dist.torque.z))
    columns = np.array(rows, dtype=float).T if rows else np.zeros((len(SIGNALS), 0))
    return {name: columns[i] for i, name in enumerate(SIGNALS)}
