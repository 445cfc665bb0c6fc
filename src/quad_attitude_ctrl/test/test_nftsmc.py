"""The backstepping NFTSMC attitude law (eqs 42-47)."""

import math

import pytest

from quad_attitude_ctrl.nftsmc import AttitudeNFTSMC, NFTSMCGains
from quad_common.law_api import AttitudeInputs
from quad_common.model import QuadrotorParams, coefficients, rotational_drift

COEFFS = coefficients(QuadrotorParams())
ZERO3 = (0.0, 0.0, 0.0)


def test_output_is_finite_where_the_printed_singular_term_would_blow_up():
    law = AttitudeNFTSMC(NFTSMCGains(), COEFFS)
    for eta, omega in [(ZERO3, ZERO3), ((0.1, -0.2, 0.3), ZERO3), (ZERO3, (0.5, -0.5, 0.0))]:
        u = law.update(AttitudeInputs(eta, omega, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), 1e-3)
        assert all(math.isfinite(v) for v in u)
    assert law.update(AttitudeInputs(ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), 1e-3) == (0.0, 0.0, 0.0)


def test_regularised_singular_term_stays_finite_at_zero_rate_error():
    law = AttitudeNFTSMC(NFTSMCGains(singular_term_epsilon=1e-3), COEFFS)
    u = law.update(AttitudeInputs((0.1, 0.1, 0.1), ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), 1e-3)
    assert all(math.isfinite(v) for v in u)


def simulate_attitude(gains, use_estimate, duration=5.0, dt=1e-3):
    """Closed loop on eqs (4)-(6) with D = 2 sin(0.8 t) on each axis; the 'estimate' is either the
    true disturbance (an ideal observer, as Theorem 3 assumes) or zero."""
    law = AttitudeNFTSMC(gains, COEFFS)
    eta, omega = [0.2, -0.15, 0.3], [0.0, 0.0, 0.0]
    g = (COEFFS.a1, COEFFS.a2, COEFFS.a3)
    worst_late = 0.0
    for k in range(int(duration / dt)):
        t = k * dt
        d = 2.0 * math.sin(0.8 * t)
        est = (d, d, d) if use_estimate else ZERO3
        u = law.update(AttitudeInputs(eta, omega, ZERO3, ZERO3, ZERO3, est, 0.0), 1e-3)
        f = rotational_drift(COEFFS, *omega)
        acc = [f[i] + g[i] * u[i] + d for i in range(3)]
        omega = [w + dt * a for w, a in zip(omega, acc)]
        eta = [e + dt * w for e, w in zip(eta, omega)]
        if t > duration - 1.0:
            worst_late = max(worst_late, max(abs(e) for e in eta))
    return worst_late


def test_closed_loop_converges_under_disturbance_with_compensation():
    assert simulate_attitude(NFTSMCGains(), use_estimate=True) < 2e-3


def test_compensation_beats_no_compensation():
    with_est = simulate_attitude(NFTSMCGains(), use_estimate=True)
    without = simulate_attitude(NFTSMCGains(), use_estimate=False)
    assert without > 5 * with_est


def test_printed_compensation_cancels_the_estimate():
    printed = simulate_attitude(NFTSMCGains(compensation="printed"), use_estimate=True)
    without = simulate_attitude(NFTSMCGains(), use_estimate=False)
    assert printed == pytest.approx(without, rel=1e-9)


def test_yaw_error_is_wrapped():
    law = AttitudeNFTSMC(NFTSMCGains(), COEFFS)
    near = law.update(AttitudeInputs((0, 0, math.pi - 0.01), ZERO3, (0, 0, -math.pi + 0.01), ZERO3, ZERO3, ZERO3,
                                     0.0), 1e-3)
    small = law.update(AttitudeInputs((0, 0, -0.02), ZERO3, ZERO3, ZERO3, ZERO3, ZERO3, 0.0), 1e-3)
    assert near[2] == pytest.approx(small[2], rel=1e-6)


@pytest.mark.parametrize("q,r", [(2.0, 1.0), (2.0, 2.0), (1.5, 1.7), (2.0, 0.5)])
def test_exponent_rules_are_enforced(q, r):
    with pytest.raises(ValueError, match="1 < r < 2 and q > r|'exponent_r': must be"):
        NFTSMCGains(exponent_q=q, exponent_r=r)
