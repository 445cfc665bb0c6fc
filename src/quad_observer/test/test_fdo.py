"""The finite-time observer (eq 39) against a known disturbance on one rotational axis."""

import math

import pytest

from quad_common.law_api import ObserverInputs
from quad_common.model import QuadrotorParams, coefficients, rotational_drift
from quad_observer.fdo import FiniteTimeObserver, ObserverGains

COEFFS = coefficients(QuadrotorParams())


def disturbance(t):
    return 2.0 * math.sin(0.8 * t), 1.0 * math.cos(1.3 * t) - 0.5, 0.5 * math.sin(2.0 * t)


def run_observer(gains: ObserverGains, dt: float, duration: float = 6.0, substeps: int = 20):
    """Rates driven by a known input and disturbance, integrated finely; observer sampled every dt."""
    obs = FiniteTimeObserver(gains, COEFFS)
    rates = [0.3, -0.2, 0.1]
    held = (0.0, 0.0, 0.0)
    errors = []
    t = 0.0
    for k in range(int(round(duration / dt))):
        t = k * dt
        est = obs.update(ObserverInputs(tuple(rates), held, 0.0), dt)
        errors.append((t, [e - d for e, d in zip(est, disturbance(t))]))
        held = (0.002 * math.sin(t), -0.001 * math.cos(2 * t), 0.0005)
        h = dt / substeps
        for j in range(substeps):  # explicit midpoint: fine enough at h = dt / 20
            tj = t + j * h
            def rhs(r, tt, held=held):
                f = rotational_drift(COEFFS, *r)
                g = (COEFFS.a1, COEFFS.a2, COEFFS.a3)
                return [f[i] + g[i] * held[i] + disturbance(tt)[i] for i in range(3)]
            k1 = rhs(rates, tj)
            mid = [r + 0.5 * h * a for r, a in zip(rates, k1)]
            rates = [r + h * a for r, a in zip(rates, rhs(mid, tj + 0.5 * h))]
    return errors


def max_error_after(errors, t0):
    return max(max(abs(e) for e in err) for t, err in errors if t >= t0)


def test_corrected_gain_order_converges_within_three_seconds_at_500_hz():
    errors = run_observer(ObserverGains(), dt=2e-3)
    assert max_error_after(errors, 3.0) < 0.01  # measured 3.1e-3


def test_estimate_error_shrinks_with_the_sampling_step():
    coarse = max_error_after(run_observer(ObserverGains(), dt=4e-3), 3.0)
    fine = max_error_after(run_observer(ObserverGains(), dt=1e-3), 3.0)
    assert fine < 0.5 * coarse


def test_printed_gain_order_is_less_accurate_than_corrected():
    corrected = max_error_after(run_observer(ObserverGains(), dt=1e-3), 3.0)
    printed = max_error_after(run_observer(ObserverGains(gain_order="printed"), dt=1e-3), 3.0)
    assert printed > 3.0 * corrected


def test_first_sample_initialises_rate_estimate_and_outputs_zero():
    obs = FiniteTimeObserver(ObserverGains(), COEFFS)
    assert obs.update(ObserverInputs((0.5, -0.5, 0.1), (0.0, 0.0, 0.0), 0.0), 1e-3) == (0.0, 0.0, 0.0)
    assert [mu[0] for mu in obs.mu] == [0.5, -0.5, 0.1]


@pytest.mark.parametrize("bad", [dict(gain_order="reversed"), dict(lipschitz=0.0), dict(table_gains=(1, -1, 1))])
def test_invalid_gains_are_refused(bad):
    with pytest.raises(ValueError):
        ObserverGains(**bad)
