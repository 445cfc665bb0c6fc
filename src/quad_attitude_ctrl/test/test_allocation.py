"""Tests of the control allocation (quad_attitude_ctrl.allocation): limits, priorities, exactness,
infeasible input, the scalar and array backends, and the unallocated acceleration."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quad_attitude_ctrl.allocation import RotorAllocator, unallocated_acceleration
from quad_common.mathops import ARRAY, SCALAR
from quad_common.model import QuadrotorParams, rotor_speeds_squared

P = QuadrotorParams()
ALLOCATOR = RotorAllocator(P)
TOP = P.rotor_speed_max ** 2
HOVER = P.mass * P.gravity
YAW_AT_HOVER = P.drag_torque_factor * HOVER / P.thrust_factor  # yaw torque with two rotors at 0, two at 2x hover


def speeds_sq(inputs):
    return rotor_speeds_squared(P, *inputs)


def within_limits(inputs, slack=1e-9):
    return all(-slack * TOP <= n <= (1 + slack) * TOP for n in speeds_sq(inputs))


commands = st.tuples(st.floats(-5.0, 150.0), st.floats(-40.0, 40.0), st.floats(-40.0, 40.0), st.floats(-0.6, 0.6))


@settings(max_examples=400, deadline=None)
@given(commands)
def test_the_output_is_always_within_the_rotor_limits(command):
    result = ALLOCATOR.allocate(*command)
    assert within_limits(result.inputs), (command, result)
    assert all(math.isfinite(u) for u in result.inputs + result.excess)
    for c, d, e in zip(command, result.inputs, result.excess):
        assert e == c - d  # what was not delivered, exactly


@settings(max_examples=300, deadline=None)
@given(st.floats(1.0, 40.0), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.02, 0.02))
def test_a_feasible_command_comes_back_unchanged_bit_for_bit(u1, u2, u3, u4):
    n = speeds_sq((u1, u2, u3, u4))
    if not all(0.0 <= v <= TOP for v in n):
        return  # not feasible: another test's business
    result = ALLOCATOR.allocate(u1, u2, u3, u4)
    assert result.inputs == (u1, u2, u3, u4) and result.excess == (0.0, 0.0, 0.0, 0.0)
    assert result.infeasible is False


def test_when_only_yaw_does_not_fit_thrust_roll_and_pitch_are_kept_and_yaw_is_cut_towards_zero():
    command = (HOVER, 0.2, -0.1, 3.0 * YAW_AT_HOVER)
    result = ALLOCATOR.allocate(*command)
    assert result.inputs[:3] == command[:3]  # thrust, roll, pitch exactly
    assert 0.0 < result.inputs[3] < command[3]
    assert result.excess[:3] == (0.0, 0.0, 0.0) and result.excess[3] > 0.0
    assert min(speeds_sq(result.inputs)) == pytest.approx(0.0, abs=1e-6 * TOP)  # yaw took what was left
    negative = ALLOCATOR.allocate(HOVER, 0.2, -0.1, -3.0 * YAW_AT_HOVER)
    assert negative.inputs[:3] == command[:3] and -command[3] < negative.inputs[3] < 0.0


def test_thrust_is_reduced_only_after_yaw_is_given_up():
    """Near full thrust a roll demand needs room on top: yaw goes first (to 0), then the thrust."""
    full = 4.0 * P.thrust_factor * TOP
    command = (0.95 * full, 10.0, 0.0, 0.05)
    result = ALLOCATOR.allocate(*command)
    assert result.inputs[1] == command[1]  # roll kept
    assert result.inputs[3] == 0.0  # yaw given up entirely (no room on top at all)
    assert result.inputs[0] < command[0]  # then thrust
    assert max(speeds_sq(result.inputs)) == pytest.approx(TOP, rel=1e-12)
    # With yaw only, at the same thrust, the thrust would not have to move: yaw is cut instead.
    yaw_only = ALLOCATOR.allocate(0.95 * full, 0.0, 0.0, 0.2)
    assert yaw_only.inputs[0] == 0.95 * full and 0.0 < yaw_only.inputs[3] < 0.2


def test_thrust_is_never_raised_roll_and_pitch_are_cut_near_zero_thrust():
    command = (0.5, 2.0, -3.0, 0.0)  # |roll| and |pitch| beyond what 0.5 N leaves the pairs
    result = ALLOCATOR.allocate(*command)
    assert result.inputs[0] == 0.5
    assert result.inputs[1] == pytest.approx(0.25) and result.inputs[2] == pytest.approx(-0.25)  # u1 / 2 each
    assert result.excess[1] > 0.0 > result.excess[2]  # excess has the sign of what was not delivered
    assert min(speeds_sq(result.inputs)) == pytest.approx(0.0, abs=1e-9 * TOP)


def test_roll_and_pitch_beyond_one_pair_are_clipped_at_full_pair_range():
    result = ALLOCATOR.allocate(4.0 * P.thrust_factor * TOP, 60.0, 0.0, 0.0)
    n = speeds_sq(result.inputs)
    assert result.inputs[1] == pytest.approx(P.thrust_factor * TOP)  # rotor 3 at w_max, rotor 1 at 0
    assert n[0] == pytest.approx(0.0, abs=1e-9 * TOP) and n[2] == pytest.approx(TOP)


@pytest.mark.parametrize("command", [(math.nan, 0.0, 0.0, 0.0), (HOVER, math.inf, 0.0, 0.0),
                                     (HOVER, 0.0, -math.inf, 0.1), (HOVER, 0.0, 0.0, math.nan)])
def test_a_non_finite_command_gives_level_hover_and_is_flagged(command):
    result = ALLOCATOR.allocate(*command)
    assert result.infeasible is True
    assert result.inputs == pytest.approx((HOVER, 0.0, 0.0, 0.0), rel=1e-12, abs=0.0)
    assert result.excess == (0.0, 0.0, 0.0, 0.0)  # replaced, not cut short: nothing for the anti-windup


def test_negative_thrust_becomes_zero_without_torque_and_is_flagged():
    result = ALLOCATOR.allocate(-2.0, 0.3, -0.2, 0.01)
    assert result.infeasible is True
    assert result.inputs == (0.0, 0.0, 0.0, 0.0)
    assert within_limits(result.inputs)
    assert result.excess == (-2.0, 0.3, -0.2, 0.01)


def test_the_array_backend_gives_the_scalar_results_member_by_member():
    rng = np.random.default_rng(3)
    u = [rng.uniform(-2.0, 130.0, 500), rng.uniform(-30.0, 30.0, 500), rng.uniform(-30.0, 30.0, 500),
         rng.uniform(-0.5, 0.5, 500)]
    u[0][:5] = [math.nan, 4.77, -1.0, 0.0, 200.0]
    batch = RotorAllocator(P, ARRAY).allocate(*u)
    for m in range(500):
        one = RotorAllocator(P, SCALAR).allocate(*(float(v[m]) for v in u))
        assert [float(v[m]) for v in batch.inputs] == list(one.inputs)
        assert [float(v[m]) for v in batch.excess] == list(one.excess)
        assert bool(batch.infeasible[m]) == one.infeasible


def test_a_larger_rotor_limit_allows_more():
    strong = RotorAllocator(dataclasses.replace(P, rotor_speed_max=2000.0))
    command = (200.0, 0.0, 0.0, 0.0)
    assert ALLOCATOR.allocate(*command).inputs[0] < 200.0 == strong.allocate(*command).inputs[0]
    with pytest.raises(ValueError, match="rotor_speed_max"):
        RotorAllocator(dataclasses.replace(P, rotor_speed_max=0.0))


def test_the_unallocated_acceleration_is_exactly_zero_when_nothing_was_limited():
    command = (0.3, -0.7, 1.9)
    assert unallocated_acceleration(command, command, 5.1, 5.1, 9.81) == (0.0, 0.0, 0.0)
    # The tilt limit scaled the horizontal demand: what it cut is unallocated.
    assert unallocated_acceleration((4.0, 0.0, 0.0), (3.0, 0.0, 0.0), 5.0, 5.0, 9.81) == (1.0, 0.0, 0.0)
    # Half the thrust delivered: half of (Vx, Vy, Vz + g) is missing.
    ex, ey, ez = unallocated_acceleration((2.0, -2.0, 1.0), (2.0, -2.0, 1.0), 6.0, 3.0, 9.81)
    assert (ex, ey) == (1.0, -1.0) and ez == pytest.approx(0.5 * (1.0 + 9.81))
