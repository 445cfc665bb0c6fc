"""Eqs (9)-(11) invert eq (8), and the limits behave as documented."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quad_attitude_ctrl.mapping import MappingLimits, thrust_and_attitude

M, G = 0.486, 9.81
NO_LIMITS = MappingLimits(vz_min=-0.99 * G, vz_max=100.0, max_tilt=1.5, tilt_reference="vertical")  # eqs (9)-(11)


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


PRINTED = NO_LIMITS
DECOUPLED = MappingLimits(vz_min=-0.99 * G, vz_max=100.0, max_tilt=1.5, tilt_reference="gravity")


def test_the_shipped_mapping_takes_the_tilt_against_gravity_and_the_printed_one_stays_available():
    assert MappingLimits().tilt_reference == "gravity"
    with pytest.raises(ValueError, match="tilt_reference must be one of vertical, gravity"):
        MappingLimits(tilt_reference="thrust")


@settings(max_examples=200, deadline=None)
@given(vx=st.floats(-6.0, 6.0), vy=st.floats(-6.0, 6.0), vz=st.floats(-0.5 * G, 10.0), psi=st.floats(-math.pi, math.pi))
def test_decoupled_tilt_is_taken_against_g_and_the_thrust_keeps_the_vertical_demand(vx, vy, vz, psi):
    u1, phi, theta, vx_applied, vy_applied, vz_applied = thrust_and_attitude(M, G, vx, vy, vz, psi, DECOUPLED)
    assert (vx_applied, vy_applied, vz_applied) == (vx, vy, vz)  # no limit acted: nothing reads as unrealized
    ax, ay, az = eq8(u1, phi, theta, psi)
    tilt = math.atan2(math.hypot(ax, ay), az + G)  # of the thrust direction
    assert tilt == pytest.approx(math.atan(math.hypot(vx, vy) / G), abs=1e-9)
    assert az == pytest.approx(vz, abs=1e-9)
    stretch = (vz + G) / G  # the horizontal thrust is m (Vx, Vy) (Vz + g) / g
    assert (ax, ay) == (pytest.approx(vx * stretch, abs=1e-9), pytest.approx(vy * stretch, abs=1e-9))


@pytest.mark.parametrize("mass_scale", [0.7, 1.0, 1.3])
def test_decoupled_tilt_gives_a_mismatched_vehicle_the_commanded_horizontal_acceleration(mass_scale):
    """A vehicle of true mass m_true hovers when the altitude law has learned Vz + g = g m_true / m. Then
    the horizontal acceleration it gets, u1 sin(...) / m_true, is the commanded Vx against g, but
    Vx m / m_true (1.43 Vx at 0.7) with the printed tilt: the mass mismatch multiplies the horizontal loop's gain."""
    vx, vy, psi = 2.0, -1.0, 0.3
    hover_vz = G * mass_scale - G
    for limits, gain in ((DECOUPLED, 1.0), (PRINTED, 1.0 / mass_scale)):
        u1, phi, theta, *_ = thrust_and_attitude(M, G, vx, vy, hover_vz, psi, limits)
        ax, ay = tuple(eq8(u1, phi, theta, psi)[i] * (1.0 / mass_scale) for i in range(2))
        assert (ax, ay) == (pytest.approx(vx * gain, rel=1e-12), pytest.approx(vy * gain, rel=1e-12))
        # and it hovers: the true vertical specific force is g
        assert math.cos(phi) * math.cos(theta) * u1 / (M * mass_scale) == pytest.approx(G, rel=1e-12)


def test_decoupled_tilt_limit_bounds_the_tilt_and_keeps_the_vertical_thrust():
    limits = MappingLimits()  # max_tilt 0.6, gravity
    u1, phi, theta, vx, vy, vz = thrust_and_attitude(M, G, 40.0, 30.0, -3.0, 0.2, limits)
    assert math.acos(math.cos(phi) * math.cos(theta)) == pytest.approx(0.6, rel=1e-12)
    assert math.hypot(vx, vy) == pytest.approx(G * math.tan(0.6), rel=1e-12) and vx / vy == pytest.approx(4 / 3)
    assert eq8(u1, phi, theta, 0.2)[2] == pytest.approx(-3.0, abs=1e-12)


LOW_THRUST = MappingLimits(max_tilt_low_thrust=0.785)  # max_tilt 0.6, gravity


@settings(max_examples=200, deadline=None)
@given(vx=st.floats(-60.0, 60.0), vy=st.floats(-60.0, 60.0), vz=st.floats(-0.75 * G, 10.0),
       psi=st.floats(-math.pi, math.pi))
def test_the_low_thrust_tilt_keeps_the_hover_horizontal_budget_within_its_bound(vx, vy, vz, psi):
    """T16: where Vz + g < g the tilt limit rises, up to max_tilt_low_thrust, as far as keeps the horizontal
    acceleration (Vz + g) tan(tilt) at g tan(max_tilt); where Vz + g >= g it is max_tilt. The vertical
    thrust is m (Vz + g) either way, and a demand within the fixed limit is not touched."""
    u1, phi, theta, *_ = thrust_and_attitude(M, G, vx, vy, vz, psi, LOW_THRUST)
    fixed = thrust_and_attitude(M, G, vx, vy, vz, psi, MappingLimits())
    ax, ay, az = eq8(u1, phi, theta, psi)
    tilt = math.atan2(math.hypot(ax, ay), az + G)  # of the thrust axis (acos(cos cos) loses small tilts)
    vertical = vz + G
    limit = math.atan(min(max(math.tan(0.6), G * math.tan(0.6) / vertical), math.tan(0.785)))
    assert tilt <= limit + 1e-9
    demanded = math.atan(math.hypot(vx, vy) / G)  # the tilt against g the demand asks for
    assert tilt == pytest.approx(min(demanded, limit), abs=1e-9)
    assert az == pytest.approx(vz, abs=1e-9)
    if demanded <= 0.6 or vertical >= G:
        assert (u1, phi, theta) == fixed[:3]


def test_the_low_thrust_tilt_is_off_by_default_and_checked():
    """The shipped limit is a fixed angle (0 = off); a bound below max_tilt is refused."""
    assert MappingLimits().max_tilt_low_thrust == 0.0
    def tilt(vz, limits):
        _, phi, theta, *_ = thrust_and_attitude(M, G, 30.0, 0.0, vz, 0.0, limits)
        return math.acos(math.cos(phi) * math.cos(theta))

    # An upward-disturbed vehicle (Vz + g = 0.8 g) asking for more than the limit: off, 0.6 rad and
    # 0.8 g tan 0.6 = 5.4 m/s^2 of horizontal acceleration; on, the hover budget g tan 0.6 = 6.7 m/s^2.
    assert tilt(-0.2 * G, MappingLimits()) == pytest.approx(0.6, rel=1e-12)
    assert 0.8 * G * math.tan(tilt(-0.2 * G, LOW_THRUST)) == pytest.approx(G * math.tan(0.6), rel=1e-9)
    # At 0.63 g the budget would need 0.83 rad: the bound holds it at 0.785.
    assert tilt(-0.37 * G, LOW_THRUST) == pytest.approx(0.785, rel=1e-9)
    with pytest.raises(ValueError, match="max_tilt_low_thrust"):
        MappingLimits(max_tilt_low_thrust=0.5)
