"""Eqs (9)-(11) invert eq (8), and the limits behave as documented."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from quad_attitude_ctrl.mapping import MappingLimits, thrust_and_attitude

M, G = 0.486, 9.81
NO_LIMITS = MappingLimits(vz_min=-0.99 * G, vz_max=100.0, max_tilt=1.5)


def eq8(u1, phi, theta, psi):
    """Eq (8) with the corrected sign of Vy."""
    vx = (math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi)) * u1 / M
    vy = (math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi)) * u1 / M
    vz = -G + math.cos(phi) * math.cos(theta) * u1 / M
    return vx, vy, vz


accel = st.floats(-15.0, 15.0)


@settings(max_examples=300, deadline=None)
@given(vx=accel, vy=accel, vz=st.floats(-0.9 * G, 20.0), psi=st.floats(-math.pi, math.pi))
def test_eqs_9_to_11_invert_eq_8(vx, vy, vz, psi):
    horizontal = math.hypot(vx, vy)
    if horizontal > (vz + G) * math.tan(NO_LIMITS.max_tilt):
        return  # outside the unclipped region
    u1, phi, theta, *_ = thrust_and_attitude(M, G, vx, vy, vz, psi, NO_LIMITS)
    back = eq8(u1, phi, theta, psi)
    assert all(abs(a - b) < 1e-9 * (1 + abs(b)) for a, b in zip(back, (vx, vy, vz)))


@settings(max_examples=200, deadline=None)
@given(vx=st.floats(-200.0, 200.0), vy=st.floats(-200.0, 200.0), vz=st.floats(-50.0, 50.0),
       psi=st.floats(-math.pi, math.pi))
def test_limits_bound_tilt_and_keep_the_vertical_thrust(vx, vy, vz, psi):
    limits = MappingLimits()
    u1, phi, theta, _, _, vz_applied = thrust_and_attitude(M, G, vx, vy, vz, psi, limits)
    assert limits.vz_min <= vz_applied <= limits.vz_max
    tilt = math.acos(math.cos(phi) * math.cos(theta))
    assert tilt <= limits.max_tilt + 1e-9
    # The vertical component of the thrust still delivers the (clipped) Vz exactly.
    assert math.isclose(eq8(u1, phi, theta, psi)[2], vz_applied, rel_tol=1e-9, abs_tol=1e-9)


def test_the_paper_raw_step_demand_is_tilt_limited():
    """Vx(0) ~ 129 m/s^2 from the raw step would ask for ~65 degrees."""
    _, phi, theta, vx, vy, _ = thrust_and_attitude(M, G, 129.0, 0.0, 0.0, 0.0, MappingLimits())
    assert math.isclose(theta, 0.6, rel_tol=1e-12) and phi == 0.0
    assert math.isclose(vx, G * math.tan(0.6), rel_tol=1e-12)
