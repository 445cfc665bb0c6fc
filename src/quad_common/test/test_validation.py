"""Plausibility checks of input messages, the tick gate's stand-ins for rejected messages, and naming
the node a stall points at. No ROS graph: messages are built with quad_common.messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_bringup.graph_config import load_run_config
from quad_common import messages
from quad_common.cdr import set_field
from quad_common.frames import OdometryFields, ReferenceSample, Wrench
from quad_common.node_watchdog import suspect_node
from quad_common.params import ParameterError
from quad_common.tick_gate import UNAVAILABLE, TickGate, any_unavailable
from quad_common.validation import TOPIC_FIELDS, Bounds, MessageCheck, checker

VALUES = load_run_config("paper").node("attitude_controller")
BOUNDS = Bounds.from_params(VALUES)
LEVEL = OdometryFields((1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0), (0.1, 0.2, 0.3), (0.01, 0.02, 0.03))


def reference_msg(n=5):
    return messages.reference_msg([ReferenceSample(*([0.5] * 3), 0.2, *([0.1] * 8))] * n, 0, 2_000_000)


def good_message(topic):
    """A plausible message of each table topic, and a setter that puts a value into field ``i``."""
    if topic in ("/quad/odom", "/quad/odom_outer", "/quad/ground_truth"):
        return messages.odometry_msg(LEVEL, 0)
    if topic == "/quad/imu":
        return messages.imu_msg(LEVEL, (0.0, 0.0, 9.81), 0)
    if topic in ("/quad/cmd/accel_z", "/quad/cmd/accel_xy", "/quad/cmd/accel_unallocated"):
        return messages.accel_msg(0, 0.1, 0.2, 0.3)
    if topic == "/quad/rotor_speeds":
        return messages.rotor_speeds_msg(0, (190.0, 200.0, 210.0, 220.0))
    if topic == "/quad/disturbance_estimate":
        return messages.vector3_msg(0, "base_link", 1.0, 2.0, 3.0)
    if topic == "/quad/cmd/wrench":
        return messages.wrench_msg(0, Wrench(4.8, 0.01, 0.02, 0.03))
    return reference_msg()


def test_bounds_come_from_the_model():
    m, g, l = VALUES["model.mass"], VALUES["model.gravity"], VALUES["model.arm_length"]
    assert BOUNDS.force == pytest.approx(1000 * m * g)
    assert BOUNDS.torque == pytest.approx(1000 * m * g * l)
    assert BOUNDS.acceleration == pytest.approx(1000 * g)
    assert BOUNDS.angular_acceleration == pytest.approx(1000 * m * g * l / VALUES["model.inertia_x"])
    heavier = Bounds.from_params({**VALUES, "model.mass": 2 * m})
    assert heavier.force == pytest.approx(2 * BOUNDS.force)


@pytest.mark.parametrize("topic", sorted(TOPIC_FIELDS))
def test_every_field_of_every_topic_rejects_nan_inf_and_absurd_values(topic):
    check = MessageCheck(topic, BOUNDS)
    assert check.check(good_message(topic)) is None
    for path, kind in TOPIC_FIELDS[topic]:
        target = f"points[0].{path}" if topic == "/quad/reference" else path
        for value in (math.nan, math.inf, -math.inf, 1.01 * getattr(BOUNDS, kind)):
            msg = good_message(topic)
            set_field(msg.points[0] if topic == "/quad/reference" else msg, path, value)
            rejection = check.check(msg)
            assert rejection is not None, (path, value)
            assert rejection.field == target
            assert (rejection.reason == "non-finite") == (not math.isfinite(value))


def test_a_quaternion_off_the_unit_sphere_is_rejected():
    msg = messages.odometry_msg(LEVEL._replace(orientation=(0.0, 0.0, 0.6, 0.6)), 0)
    rejection = checker("/quad/odom", VALUES).check(msg)
    assert rejection.field == "pose.pose.orientation" and "norm" in rejection.reason


def test_a_reference_without_points_or_entries_is_rejected():
    check = checker("/quad/reference", VALUES)
    empty = reference_msg()
    empty.points = []
    assert "no trajectory point" in check.check(empty).reason
    broken = reference_msg()
    broken.points[3].velocities = []
    assert check.check(broken).field == "points[3]"
    absurd = reference_msg()
    absurd.points[4].accelerations[0].angular.z = 1e12
    assert check.check(absurd).field == "points[4].accelerations[0].angular.z"


def test_a_topic_without_a_table_is_refused():
    with pytest.raises(KeyError, match="/quad/attitude_setpoint"):
        checker("/quad/attitude_setpoint", VALUES)


def test_the_paper_run_stays_far_inside_every_bound():
    """No false rejections: the in-process paper run's signals use at most a small fraction of their
    bounds (the graph with no faults must stay bit-identical to the oracle)."""
    from quad_bringup.simulator import simulate

    log = simulate(load_run_config("paper")).log
    l = VALUES["model.arm_length"]
    checks = {
        "position": np.abs([log["x"], log["y"], log["z"]]).max(),
        "velocity": np.abs([log["vx"], log["vy"], log["vz"]]).max(),
        "angular_rate": np.abs([log["phi_dot"], log["theta_dot"], log["psi_dot"]]).max(),
        "acceleration": np.abs([log["vx_cmd"], log["vy_cmd"], log["vz_cmd"]]).max(),
        "force": np.abs(log["u1"]).max(),
        "torque": max(np.abs(log["u2"]).max() * l, np.abs(log["u3"]).max() * l, np.abs(log["u4"]).max()),
        "angular_acceleration": np.abs([log["d_hat_phi"], log["d_hat_theta"], log["d_hat_psi"]]).max(),
    }
    for kind, peak in checks.items():
        assert peak < 0.01 * getattr(BOUNDS, kind), (kind, peak)


def test_the_plant_refuses_limits_the_controllers_would_call_implausible():
    with pytest.raises(ParameterError, match="plausibility bound"):
        load_run_config("paper", ["plant.limits.max_abs_position_m=20000"])


def test_the_failsafe_deadline_must_leave_time_for_the_stall_reports():
    with pytest.raises(ParameterError, match="stall report"):
        load_run_config("paper", ["plant.failsafe.deadline_s=0.5"])  # 0.2 x 5 s = 1 s
    with pytest.raises(ParameterError, match="failsafe.hold_s"):
        load_run_config("paper", ["plant.failsafe.hold_s=-1"])


# The tick gate --------------------------------------------------------------------------------------

def gate(required=("a", "b"), step=1, **options):
    fired = []
    g = TickGate(lambda k: required, lambda k, inputs: fired.append((k, dict(inputs))), step=step, **options)
    g.inputs.update(required)
    return g, fired


def test_a_stand_in_completes_the_tick_only_once_it_has_waited_and_a_plausible_message_replaces_it():
    g, fired = gate()
    g.put("a", 0, "a0")
    g.substitute("b", 0, "last good b")
    assert fired == []  # it waits: the tick's plausible message may still come
    g.apply_stand_ins()
    assert fired == [(0, {"a": "a0", "b": "last good b"})]
    g.substitute("a", 1, UNAVAILABLE)
    g.put("a", 1, "a1")  # the plausible message of the same tick wins
    g.put("b", 1, "b1")
    assert fired[-1] == (1, {"a": "a1", "b": "b1"})


def test_a_rejected_message_that_arrives_first_does_not_decide_the_tick():
    """Issue 15, item 5: NaN odometry stamped for tick k arrived before the real one and its stand-in made
    the tick fire; 2944 of 4001 ticks differed from the undisturbed run. The stand-in now waits."""
    g, fired = gate(("odom", "wrench"))
    g.substitute("odom", 0, "held odom")  # the bad message, early
    g.put("wrench", 0, "w0")
    g.apply_stand_ins(waited_since_ns=0)  # the watchdog came before the wait was over: nothing happens
    assert fired == []
    g.put("odom", 0, "odom0")  # the real one
    assert fired == [(0, {"odom": "odom0", "wrench": "w0"})]


def test_a_stand_in_for_a_tick_further_ahead_waits_until_that_tick_is_next():
    g, fired = gate()
    g.substitute("a", 3, "held a")
    g.apply_stand_ins()
    for k in range(3):
        g.put("a", k, f"a{k}")
        g.put("b", k, f"b{k}")
    g.put("b", 3, "b3")
    assert [k for k, _ in fired] == [0, 1, 2]  # tick 3 waits for its own message first
    g.put("a", 3, "a3")
    assert fired[-1] == (3, {"a": "a3", "b": "b3"})


def test_messages_beyond_the_horizon_are_dropped_and_counted():
    dropped = []
    g, fired = gate(horizon=10, on_dropped=lambda name, tick: dropped.append((name, tick)))
    for tick in range(1000, 5000):  # a flood of future stamps: nothing queues up
        g.put("a", tick, "future")
    assert len(dropped) == 4000 and not g.pending
    g.put("a", 10, "a10")  # within the horizon (the next tick, 0, plus 10): kept for its turn
    assert list(g.pending) == [10]


def test_ticks_flown_on_stand_ins_in_a_row_lose_the_input():
    lost = []
    g, fired = gate(streak_limit=3, on_lost=lambda name, reason: lost.append((name, reason)))
    for k in range(5):
        g.put("a", k, f"a{k}")
        g.substitute("b", k, "held b")
        g.apply_stand_ins()
    assert len(fired) == 5 and lost == [("b", "3 ticks in a row rejected")]  # once, not at every tick after
    g.put("a", 5, "a5")
    g.put("b", 5, "b5")  # recovered: the count starts again
    assert g.streaks["b"] == 0 and "b" not in g.lost


def test_a_stale_input_of_a_real_time_gate_is_lost_once():
    """Issue 15, item 1: a dead altitude node in real time left the attitude node flying on its last Vz."""
    lost = []
    fired = []
    g = TickGate(lambda k: ("odom", "accel_z"), lambda k, inputs: fired.append(k), realtime=True,
                 trigger="odom", stale_after=10, on_lost=lambda name, reason: lost.append((name, reason)))
    g.inputs.update(("odom", "accel_z"))
    g.put("accel_z", 0, "vz0")
    for k in range(25):
        g.put("odom", k, f"odom{k}")
    assert len(fired) == 25 and lost == [("accel_z", "no new message for 11 ticks")]
    g.put("accel_z", 30, "vz30")
    assert "accel_z" not in g.lost


def test_a_stand_in_never_displaces_a_plausible_message():
    g, fired = gate()
    g.put("a", 0, "a0")
    g.substitute("a", 0, "stale")
    g.put("b", 0, "b0")
    assert fired == [(0, {"a": "a0", "b": "b0"})]
    g.put("a", 1, "a1")
    g.put("a", 1, "duplicate")  # the first plausible message of a tick is the one used
    g.put("b", 1, "b1")
    assert fired[-1][1]["a"] == "a1"


def test_a_message_stamped_ahead_waits_for_its_turn():
    """A stray complete tick far ahead must not make the gate skip the ticks in between (the lockstep
    graph would stall on them)."""
    g, fired = gate(step=5)
    g.put("a", 50, "a50")
    g.put("b", 50, "b50")
    assert fired == []
    for k in (0, 5):
        g.put("a", k, f"a{k}")
        g.put("b", k, f"b{k}")
    assert [k for k, _ in fired] == [0, 5]
    assert g.missing() == ["a", "b"]


def test_unavailable_is_spotted():
    assert any_unavailable({"a": 1, "b": UNAVAILABLE})
    assert not any_unavailable({"a": 1})


# Naming the lost node ----------------------------------------------------------------------------------

@pytest.mark.parametrize("waiting, dead", [
    ({}, "attitude_controller"),
    ({"attitude_controller": ["/quad/cmd/accel_z"], "position_controller": ["/quad/odom_outer"]},
     "altitude_controller"),
    ({"attitude_controller": ["/quad/disturbance_estimate"],
      "altitude_controller": ["/quad/odom_outer", "/quad/reference"]}, "disturbance_observer"),
    ({"attitude_controller": ["/quad/cmd/accel_z"], "altitude_controller": ["/quad/reference"]}, "reference"),
    # breadth first: the observer is alive (it waits for the attitude node's wrench), the altitude node is not
    ({"attitude_controller": ["/quad/disturbance_estimate", "/quad/cmd/accel_z"],
      "disturbance_observer": ["/quad/cmd/wrench"]}, "altitude_controller"),
    # waits only for the (running) plant: its own output was lost
    ({"attitude_controller": ["/quad/odom"]}, "attitude_controller"),
])
def test_the_stall_reports_lead_to_the_node_that_stopped(waiting, dead):
    assert suspect_node("/quad/cmd/wrench", waiting) == dead
