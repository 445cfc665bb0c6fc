"""Euler angles, quaternions, body rates: the conversions every message goes through."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from quad_common.frames import (
    VehicleState,
    body_rates_to_euler_rates,
    euler_rates_to_body_rates,
    euler_to_quaternion,
    inputs_to_wrench,
    measured,
    quaternion_to_euler,
    rotation_matrix,
    wrench_to_inputs,
)

angle = st.floats(-math.pi + 1e-6, math.pi - 1e-6)
pitch = st.floats(-1.5, 1.5)
rate = st.floats(-20.0, 20.0)


@settings(max_examples=300, deadline=None)
@given(phi=angle, theta=pitch, psi=angle)
def test_quaternion_round_trip_and_unit_norm(phi, theta, psi):
    q = euler_to_quaternion(phi, theta, psi)
    assert abs(sum(c * c for c in q) - 1.0) < 1e-12
    back = quaternion_to_euler(*q)
    assert all(abs(math.remainder(a - b, 2 * math.pi)) < 1e-9 for a, b in zip(back, (phi, theta, psi)))


@settings(max_examples=300, deadline=None)
@given(phi=angle, theta=pitch, a=rate, b=rate, c=rate)
def test_euler_rate_body_rate_round_trip(phi, theta, a, b, c):
    p, q, r = euler_rates_to_body_rates(phi, theta, a, b, c)
    back = body_rates_to_euler_rates(phi, theta, p, q, r)
    assert all(abs(x - y) < 1e-9 * (1 + abs(y)) / math.cos(theta) ** 2 for x, y in zip(back, (a, b, c)))


def test_body_rates_are_the_angular_velocity_of_the_rotation():
    """omega_body from the finite-difference of R agrees with euler_rates_to_body_rates."""
    phi, theta, psi = 0.3, -0.4, 1.1
    rates = (0.7, -0.2, 0.5)
    h = 1e-6
    r0 = rotation_matrix(phi, theta, psi)
    r1 = rotation_matrix(phi + h * rates[0], theta + h * rates[1], psi + h * rates[2])
    # Skew matrix of omega_body = R^T dR/dt.
    dr = [[(r1[i][j] - r0[i][j]) / h for j in range(3)] for i in range(3)]
    skew = [[sum(r0[k][i] * dr[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    omega = (skew[2][1], skew[0][2], skew[1][0])
    expected = euler_rates_to_body_rates(phi, theta, *rates)
    assert all(abs(a - b) < 1e-5 for a, b in zip(omega, expected))


def test_measured_state_equals_the_true_state_to_round_off():
    s = VehicleState(1.0, -2.0, 3.0, 0.5, -0.25, 0.1, 0.2, -0.3, 2.5, 0.4, -0.6, 0.9)
    m = measured(s)
    assert all(abs(a - b) < 1e-12 for a, b in zip(m, s))


def test_wrench_round_trip():
    u = (4.7, 0.01, -0.02, 0.003)
    back = wrench_to_inputs(0.25, inputs_to_wrench(0.25, *u))
    assert all(abs(a - b) < 1e-15 for a, b in zip(back, u))
