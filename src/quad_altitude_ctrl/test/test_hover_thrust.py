"""The hover-thrust estimate of the altitude loop (docs/paper-notes.md A8) and ADIFTSMC with it."""

import dataclasses
import math

import numpy as np
import pytest

from quad_altitude_ctrl.adiftsmc import ADIFTSMCGains, AltitudeADIFTSMC
from quad_altitude_ctrl.hover_thrust import HoverThrustEstimate
from quad_common.law_api import AltitudeInputs, AxisInputs
from quad_common.mathops import ARRAY
from quad_common.model import QuadrotorParams, coefficients

B3 = coefficients(QuadrotorParams()).b3
G = QuadrotorParams().gravity
OFF = ADIFTSMCGains(hover_thrust_time_constant=0.0)


def fly(gains, mass_scale=1.0, duration=15.0, dt=0.01, substeps=10, delivered=1.0,
        disturbance=lambda t: 0.0, z_d=lambda t: (math.sin(t), math.cos(t), -math.sin(t))):
    """The vertical channel of a vehicle of mass_scale x the nominal mass: z'' = (Vz + g) / mass_scale - g +
    b3 z' + D, with the inner loop delivering only ``delivered`` x the specific force Vz + g and reporting
    the rest to anti_windup (as the allocation does). Returns (times, errors, law)."""
    law = AltitudeADIFTSMC(gains, B3)
    z, zd = 0.001, 0.0
    times, errors = [], []
    for k in range(int(round(duration / dt))):
        t = k * dt
        ref = z_d(t)
        vz = law.update(AltitudeInputs(AxisInputs(z, zd, *ref)), dt)
        force = delivered * (vz + G)
        times.append(t)
        errors.append(z - ref[0])
        h = dt / substeps
        for j in range(substeps):
            acc = force / mass_scale - G + B3 * zd + disturbance(t + j * h)
            zd += h * acc
            z += h * zd
        law.anti_windup(vz - (force - G))
    return times, errors, law


def late_max(times, errors, after=5.0):
    return max(abs(e) for t, e in zip(times, errors) if t >= after)


@pytest.mark.parametrize("mass_scale", [0.7, 1.3])
def test_the_estimate_learns_the_mass_ratio_and_removes_the_steady_altitude_error(mass_scale):
    """Without the estimate a mismatched vehicle tracks sin t only with a steady error (Table 1's gains);
    with it the ratio converges to m / m_true and the error shrinks by far more than half."""
    times, errors, law = fly(ADIFTSMCGains(), mass_scale)
    assert law.hover_thrust.ratio == pytest.approx(1.0 / mass_scale, rel=0.01)
    unscaled = late_max(*fly(OFF, mass_scale)[:2])
    assert unscaled > 0.05  # the error the estimate is for
    assert late_max(times, errors) < 0.25 * unscaled


def test_off_is_the_printed_law_bit_for_bit_and_the_nominal_vehicle_stays_nominal():
    times, errors, law = fly(OFF)
    assert law.hover_thrust.ratio == 1.0
    estimate = HoverThrustEstimate(0.0, (0.5, 2.0), G, B3)
    assert estimate.scale(1.2345, 0.3, 0.01) == 1.2345 and estimate.unscale(-4.5) == -4.5
    # On the nominal vehicle the estimate stays at 1 (up to the Euler step's drag term), the run as off.
    _, _, on = fly(ADIFTSMCGains())
    assert on.hover_thrust.ratio == pytest.approx(1.0, abs=2e-3)


def test_thrust_the_inner_loop_did_not_deliver_is_not_read_as_mass():
    """The allocation delivers 80 % of the specific force and reports the rest: the vehicle is nominal, so
    the estimate must stay near 1 instead of learning 0.8."""
    _, _, law = fly(ADIFTSMCGains(), delivered=0.8, duration=5.0)
    assert law.hover_thrust.ratio == pytest.approx(1.0, abs=5e-3)


def test_no_thrust_delivered_keeps_the_estimate_and_a_non_finite_sample_is_ignored():
    estimate = HoverThrustEstimate(1.0, (0.5, 2.0), G, B3)
    estimate.scale(0.0, 0.0, 0.01)
    estimate.delivered(G)  # none of the thrust arrived: the ratio says nothing
    estimate.scale(0.0, -0.1, 0.01)
    assert estimate.ratio == 1.0
    estimate.scale(0.0, math.nan, 0.01)
    assert estimate.ratio == 1.0


def test_the_estimate_is_bounded_and_restart_skips_one_correction():
    estimate = HoverThrustEstimate(0.05, (0.5, 2.0), G, B3)
    velocity = 0.0
    for _ in range(200):  # a vehicle that accelerates up at 3 g on hover thrust: far beyond the range
        estimate.scale(0.0, velocity, 0.01)
        velocity += 0.01 * 3.0 * G
    assert estimate.ratio == 2.0
    estimate.restart()
    assert estimate.scale(0.0, velocity + 5.0, 0.01) == pytest.approx(G / 2.0 - G)  # no correction


def test_align_with_the_estimate_reproduces_the_previous_output():
    _, _, law = fly(ADIFTSMCGains(), 1.3, duration=6.0)
    assert law.hover_thrust.ratio < 0.9
    inputs = AltitudeInputs(AxisInputs(0.02, 0.5, 0.0, 0.5, -0.2))
    law.align(1.75, inputs)
    assert law.update(inputs, 0.01) == pytest.approx(1.75, abs=1e-9)


def test_array_backend_matches_the_scalar_one():
    gains = ADIFTSMCGains()
    scalar = AltitudeADIFTSMC(gains, B3)
    batch = AltitudeADIFTSMC(gains, B3, ARRAY)
    z = np.array([0.0, 0.05])
    for k in range(50):
        v = np.array([0.01 * k, -0.02 * k])
        out = batch.update(AltitudeInputs(AxisInputs(z, v, 0.0, 0.0, 0.0)), 0.01)
        first = scalar.update(AltitudeInputs(AxisInputs(0.0, 0.01 * k, 0.0, 0.0, 0.0)), 0.01)
        batch.anti_windup(np.zeros(2))
        scalar.anti_windup(0.0)
        assert out[0] == pytest.approx(first, rel=1e-12, abs=1e-12)
    assert batch.hover_thrust.ratio.shape == (2,)


@pytest.mark.parametrize("changes,match", [
    ({"hover_thrust_time_constant": -1.0}, "hover_thrust_time_constant"),
    ({"hover_thrust_range": (1.1, 2.0)}, "must hold 1"),
    ({"hover_thrust_range": (0.0, 2.0)}, "hover_thrust_range"),
])
def test_bad_settings_are_refused(changes, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(ADIFTSMCGains(), **changes)


def test_a_stale_velocity_sample_is_not_read_as_zero_acceleration():
    """A real-time graph can see the same odometry twice: that sample corrects nothing, and the next
    difference spans both periods, so a nominal vehicle keeps r = 1 (without the guard the stale sample
    reads as no acceleration, and the next as twice the true one)."""
    estimate = HoverThrustEstimate(0.5, (0.5, 2.0), G, 0.0)
    estimate.scale(2.0, 0.0, 0.01)
    rising = [0.0, 0.02, 0.02, 0.06]  # accelerating at 2 m/s^2 on Vz = 2, the second 0.02 stale
    for v in rising[1:]:
        estimate.scale(2.0, v, 0.01)
        assert estimate.ratio == pytest.approx(1.0, abs=1e-12)
