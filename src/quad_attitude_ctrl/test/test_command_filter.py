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


# The authority bound (T17): the filter's acceleration stays within a limit the inner loop computes.

def _run(f, commands, limits):
    return [f.update(c, a) for c, a in zip(commands, limits)]


def test_an_unbinding_limit_leaves_the_filter_exact_bit_for_bit():
    """A limit the filter never reaches (or none) gives the linear filter's outputs exactly."""
    rng = np.random.default_rng(3)
    commands = np.repeat(rng.uniform(-0.02, 0.02, 100), 5).tolist()  # held for 5 ticks, as at the outer rate
    free = _run(CommandFilter(CommandFilterGains(), 0.002), commands, [None] * len(commands))
    loose = _run(CommandFilter(CommandFilterGains(), 0.002), commands, [1e6] * len(commands))
    assert free == loose


@pytest.mark.parametrize("limit", [20.0, 80.0, 300.0])
def test_a_bound_limits_the_acceleration_and_the_step_arrives_without_overshoot(limit):
    """A 0.6 rad step (the tilt limit from level): the mean acceleration never exceeds the bound, the
    outputs stay consistent (the rate is the integral of the acceleration, the value of the rate) and
    the value settles on the command, passing it by at most a few percent (the linear filter's own
    response from the state where the bound lets go of it)."""
    dt = 0.002
    f = CommandFilter(CommandFilterGains(), dt)
    f.update(0.0, limit)
    out = _run(f, [0.6] * 1500, [limit] * 1500)
    values, rates, accels = (np.array([o[i] for o in out]) for i in range(3))
    assert np.max(np.abs(accels)) <= limit * (1 + 1e-12)
    assert np.allclose(np.diff(rates), accels[:-1] * dt, atol=1e-12)
    bounded = np.abs(accels[:-1]) >= limit * (1 - 1e-9)  # held at the bound: x, x' integrated exactly for it
    assert bounded.any()
    assert np.allclose(np.diff(values)[bounded], (rates[:-1] * dt + 0.5 * accels[:-1] * dt * dt)[bounded], atol=1e-12)
    assert values.max() < 0.6 * 1.04
    assert values[-1] == pytest.approx(0.6, abs=1e-6)
    # Time-optimal within the bound: not much slower than bang-bang (2 sqrt(0.6 / A)) once the bound acts.
    arrival = np.argmax(values > 0.6 - 0.01) * dt
    assert arrival < 1.6 * 2.0 * math.sqrt(0.6 / limit) + 0.1


def test_the_bound_works_on_arrays_like_on_floats():
    """The batch path (ops=ARRAY) gives each member the scalar path's outputs."""
    from quad_common.mathops import ARRAY, SCALAR
    limits = np.array([15.0, 60.0, 1e6])
    batch = CommandFilter(CommandFilterGains(), 0.002, ARRAY)
    singles = [CommandFilter(CommandFilterGains(), 0.002, SCALAR) for _ in limits]
    commands = [0.0] + [0.5] * 50 + [-0.3] * 200
    for c in commands:
        b = batch.update(np.full(3, c), limits)
        s = [f.update(c, float(a)) for f, a in zip(singles, limits)]
        for i in range(3):
            assert np.allclose([b[j][i] for j in range(3)], s[i], rtol=1e-12, atol=1e-12)


def test_the_share_is_checked():
    assert CommandFilterGains().authority_share == 1.0
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="authority_share"):
            CommandFilterGains(authority_share=bad)


def test_the_authority_is_a_rotor_pairs_differential_thrust_at_the_commanded_thrust():
    from quad_attitude_ctrl.allocation import roll_pitch_authority
    from quad_common.model import QuadrotorParams
    m = QuadrotorParams()
    roll, pitch = roll_pitch_authority(m, m.mass * m.gravity)
    assert roll == pytest.approx(m.arm_length / m.inertia_x * 0.5 * m.mass * m.gravity, rel=1e-12)  # 155 rad/s^2
    assert pitch == pytest.approx(m.arm_length / m.inertia_y * 0.5 * m.mass * m.gravity, rel=1e-12)
    assert roll_pitch_authority(m, -1.0) == (0.0, 0.0)
    top = m.arm_length / m.inertia_x * m.thrust_factor * m.rotor_speed_max**2  # a pair: one rotor at w_max
    assert roll_pitch_authority(m, 1e4)[0] == pytest.approx(top, rel=1e-12)


@pytest.mark.parametrize("share", [0.0, 0.5, 1.0])
def test_the_inner_loop_keeps_the_set_point_within_the_authority_the_thrust_leaves(share):
    """A full-tilt demand from level with a disturbance estimate: with a share, every tick's phi_d'' and
    theta_d'' stay within share x the authority at that tick's thrust less |estimate| (or a quarter of the
    share where the estimate takes more); 0 leaves the filter linear (hundreds of rad/s^2 here)."""
    from quad_attitude_ctrl.allocation import roll_pitch_authority
    from quad_attitude_ctrl.params import ATTITUDE_LAWS, inner_loop_from_params
    from quad_bringup.graph_config import load_run_config

    values = dict(load_run_config("paper").node("attitude_controller"))
    values["command_filter.authority_share"] = share
    loop = inner_loop_from_params(values, ATTITUDE_LAWS.build(values))
    estimate = (20.0, -200.0, 1.0)  # rad/s^2; pitch: more than the authority
    peak = 0.0
    for k in range(300):
        demand = (8.0, -6.0, -3.0) if k < 150 else (-8.0, 6.0, 2.0)
        loop.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), demand, (0.0, 0.0, 0.0), estimate)
        u1 = loop.model.mass * math.sqrt(sum(a * a for a in loop.applied_acceleration[:2]) * (1 + demand[2] / 9.81) ** 2
                                         + (demand[2] + 9.81) ** 2)
        accelerations = loop.setpoint.accelerations[:2]
        peak = max(peak, *map(abs, accelerations))
        if share:
            for a, authority, d in zip(accelerations, roll_pitch_authority(loop.model, u1), estimate):
                assert abs(a) <= max(share * authority - abs(d), 0.25 * share * authority) * (1 + 1e-9)
    assert (peak > 300.0) == (share == 0.0)
