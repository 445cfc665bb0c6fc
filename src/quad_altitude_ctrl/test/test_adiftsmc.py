"""The ADIFTSMC altitude law (eqs 12-17): corrected reading against the printed one."""

import math

import pytest

from quad_altitude_ctrl.adiftsmc import ADIFTSMCGains, AltitudeADIFTSMC
from quad_common.law_api import AltitudeInputs, AxisInputs
from quad_common.model import QuadrotorParams, coefficients

B3 = coefficients(QuadrotorParams()).b3


def fly(gains, duration=10.0, dt=0.01, z0=0.5, disturbance=lambda t: 0.0, z_d=lambda t: (0.0, 0.0, 0.0),
        substeps=10):
    """z'' = b3 z' + Vz + D (eq 3), Vz held for dt; returns (times, errors, law)."""
    law = AltitudeADIFTSMC(gains, B3)
    z, zd = z0, 0.0
    times, errors = [], []
    for k in range(int(round(duration / dt))):
        t = k * dt
        ref = z_d(t)
        vz = law.update(AltitudeInputs(AxisInputs(z, zd, *ref)), dt)
        times.append(t)
        errors.append(z - ref[0])
        h = dt / substeps
        for j in range(substeps):
            acc = B3 * zd + vz + disturbance(t + j * h)
            zd += h * acc
            z += h * zd
    return times, errors, law


def late_max(times, errors, after):
    return max(abs(e) for t, e in zip(times, errors) if t >= after)


def test_corrected_reading_is_damped_and_follows_the_terminal_law():
    """On S = 0: e'' + lambda e' + lambda beta sig^{q/r}(e) = 0. With lambda = 50 the fast mode dies in
    ~0.1 s, leaving e' = -beta sig^{q/r}(e), whose solution is e^{1-q/r} = e0^{1-q/r} - (1-q/r) beta t."""
    gains = ADIFTSMCGains()
    times, errors, _ = fly(gains, z0=0.5)
    late = [e for t, e in zip(times, errors) if t >= 0.5]
    assert all(b <= a + 1e-12 for a, b in zip(late, late[1:]))  # monotone: no oscillation
    assert min(errors) >= 0.0  # no overshoot
    p = 1.0 - gains.exponent_q / gains.exponent_r
    predicted = (0.5**p - p * gains.beta_z * 6.0) ** (1.0 / p)
    assert errors[times.index(6.0)] == pytest.approx(predicted, rel=0.05)


def test_corrected_reading_reaches_zero_in_finite_time():
    gains = ADIFTSMCGains()
    p = 1.0 - gains.exponent_q / gains.exponent_r
    reach = 0.05**p / (p * gains.beta_z)  # 7.6 s from 5 cm
    times, errors, _ = fly(gains, z0=0.05, duration=reach + 2.0)
    assert late_max(times, errors, reach + 1.0) < 1e-3


def test_printed_reading_does_not_converge():
    """As printed, motion on S = 0 is e'' = -lambda (e + beta sig^{q/r}(e)): undamped."""
    times, errors, _ = fly(ADIFTSMCGains(surface_reading="printed"))
    late = [e for t, e in zip(times, errors) if t >= 2.0]
    sign_changes = sum(1 for a, b in zip(late, late[1:]) if a * b < 0.0)
    assert sign_changes > 10  # oscillating ...
    assert max(abs(e) for e in late) > 0.4  # ... with the whole 0.5 m offset's amplitude


def test_corrected_reading_tracks_sin_t_under_the_paper_disturbance():
    times, errors, law = fly(ADIFTSMCGains(), duration=15.0, z0=0.001,
                             disturbance=lambda t: 2.0 * math.sin(0.8 * t),
                             z_d=lambda t: (math.sin(t), math.cos(t), -math.sin(t)))
    assert late_max(times, errors, 5.0) < 0.06


def test_adaptive_gains_stay_within_their_limits_under_a_large_transient():
    gains = ADIFTSMCGains(adaptation_rates=(50.0, 50.0, 50.0), gain_limits=(3.0, 2.0, 1.0))
    _, _, law = fly(gains, z0=5.0, disturbance=lambda t: 2.0 * math.sin(0.8 * t))
    for a, limit in zip(law.adaptive_gains, gains.gain_limits):
        assert 0.0 <= a <= limit
    assert max(law.adaptive_gains) > 0.0


def test_adaptive_gains_grow_only_while_the_surface_is_off_zero():
    _, _, law = fly(ADIFTSMCGains(), z0=0.0, duration=2.0)
    assert law.adaptive_gains == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("q,r", [(5.0, 3.0), (3.0, 3.0), (-1.0, 3.0)])
def test_exponents_must_satisfy_zero_lt_q_lt_r(q, r):
    with pytest.raises(ValueError, match="0 < q < r|'exponent_q': must be"):
        ADIFTSMCGains(exponent_q=q, exponent_r=r)
