"""The second-order command filter that supplies eta_d' and eta_d''."""

import math

import numpy as np
import pytest

from quad_attitude_ctrl.command_filter import CommandFilter, CommandFilterGains, zoh_discretize


def test_zoh_discretisation_matches_a_fine_integration():
    a = np.array([[0.0, 1.0], [-1600.0, -72.0]])
    b = np.array([0.0, 1600.0])
    phi, gamma = zoh_discretize(a, b, 0.002)
    x = np.array([0.3, -1.0])
    fine = x.copy()
    n, h = 200, 0.002 / 200
    rhs = lambda v: a @ v + b * 0.7  # noqa: E731
    for _ in range(n):  # RK4
        k1 = rhs(fine)
        k2 = rhs(fine + 0.5 * h * k1)
        k3 = rhs(fine + 0.5 * h * k2)
        fine = fine + h / 6 * (k1 + 2 * k2 + 2 * k3 + rhs(fine + h * k3))
    assert np.allclose(phi @ x + gamma * 0.7, fine, atol=1e-10)


def test_filter_tracks_a_sine_with_consistent_derivatives():
    dt = 0.002
    f = CommandFilter(CommandFilterGains(), dt)
    out = [f.update(math.sin(k * dt)) for k in range(5000)]
    values = np.array([o[0] for o in out])
    rates = np.array([o[1] for o in out])
    accels = np.array([o[2] for o in out])
    late = slice(2000, None)
    # The rate output is the derivative of the value output (central differences).
    assert np.max(np.abs(np.gradient(values, dt)[late] - rates[late])) < 1e-3
    # The acceleration output is the mean over the coming interval: a forward difference of the rate.
    assert np.max(np.abs(np.diff(rates)[late] / dt - accels[:-1][late])) < 1e-9
    assert np.max(np.abs(accels[late] + np.sin(np.arange(5000) * dt)[late])) < 0.1
    # A slow sine passes with a small lag: the error is at most a few percent of the amplitude.
    t = np.arange(5000) * dt
    assert np.max(np.abs(values[late] - np.sin(t[late]))) < 0.05


def test_first_input_starts_the_filter_at_rest():
    f = CommandFilter(CommandFilterGains(), 0.002)
    value, rate, accel = f.update(0.4)
    assert (value, rate) == (0.4, 0.0)
    assert abs(accel) < 1e-9  # round-off of the discretised matrices only


def test_filter_is_exact_at_any_rate():
    """The same step response at two rates, sampled at common instants."""
    coarse = CommandFilter(CommandFilterGains(), 0.004)
    fine = CommandFilter(CommandFilterGains(), 0.001)
    coarse.update(0.0)
    fine.update(0.0)
    c = [coarse.update(1.0)[0] for _ in range(50)]
    f = [fine.update(1.0)[0] for _ in range(200)]
    assert c[10] == pytest.approx(f[40], abs=1e-12)
    assert c[49] == pytest.approx(f[196], abs=1e-12)
