"""Tests of the plant: dynamics (eqs 1-8), RK4 integration, actuators, disturbances, limits, parameters."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quad_common.mathops import ARRAY, SCALAR
from quad_common.model import QuadrotorParams, coefficients, mix, rotor_speeds_squared
from quad_common.params import ParameterError, load_node_parameters, read_parameter_file
from quad_common.shared_params import SHARED_SCHEMA
from quad_plant.disturbances import Disturbance
from quad_plant.dynamics import (
    PHI,
    PSI,
    STATE_NAMES,
    STATE_SIZE,
    VZ,
    PlantLimits,
    QuadrotorPlant,
    X,
    Z,
    check_limits,
    derivatives,
    status_name,
)
from quad_plant.params import (
    PLANT_NODE_SCHEMA,
    PLANT_SCHEMA,
    disturbance_from_params,
    limits_from_params,
    plant_from_params,
)

P = QuadrotorParams()
HOVER = P.mass * P.gravity
CONFIG = Path(__file__).resolve().parents[2] / "quad_bringup" / "config"


def run(plant, u, duration, dt):
    n = int(round(duration / dt))
    for k in range(n):
        plant.step(k * dt, dt, *u)
    return plant.state


# Equilibrium and free fall ---------------------------------------------------------------------------

def test_state_layout():
    assert STATE_SIZE == 12 and len(STATE_NAMES) == 12
    assert STATE_NAMES[X] == "x" and STATE_NAMES[VZ] == "vz" and STATE_NAMES[PSI] == "psi"


def test_hover_equilibrium_holds_for_5_s():
    state0 = [1.0, -2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0]  # any position and yaw
    plant = QuadrotorPlant(P, None, SCALAR, substeps=2, state0=state0)
    state = run(plant, (HOVER, 0.0, 0.0, 0.0), 5.0, 2e-3)
    assert max(abs(a - b) for a, b in zip(state, state0)) < 1e-12
    assert not plant.saturated
    assert plant.omega_r == pytest.approx(0.0, abs=1e-9)
    assert plant.rotor_speeds[0] == pytest.approx(math.sqrt(HOVER / (4 * P.thrust_factor)))


def test_free_fall_matches_linear_ode_solution():
    # u1 = 0: z'' = -g + b z' (b = b3 < 0). Exact: z'(t) = (v0 - g/b) e^{bt} + g/b,
    # z(t) = z0 + (v0 - g/b)(e^{bt} - 1)/b + g t/b
    z0, v0 = 10.0, 1.5
    state0 = [0.0, 0.0, z0, 0.0, 0.0, v0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    plant = QuadrotorPlant(P, None, SCALAR, state0=state0)
    b, g = coefficients(P).b3, P.gravity
    assert b < 0.0
    dt = 0.01
    for k in range(200):
        plant.step(k * dt, dt, 0.0, 0.0, 0.0, 0.0)
        t = (k + 1) * dt
        z = z0 + (v0 - g / b) * math.expm1(b * t) / b + g * t / b
        vz = (v0 - g / b) * math.exp(b * t) + g / b
        assert plant.state[Z] == pytest.approx(z, abs=1e-10)
        assert plant.state[VZ] == pytest.approx(vz, abs=1e-10)
    # drag is visible: without it z would be z0 + v0 t - g t^2 / 2
    assert abs(plant.state[Z] - (z0 + v0 * 2.0 - g * 2.0)) > 1e-4
    assert plant.state[X] == 0.0 and not plant.saturated


def test_derivatives_eq_1_to_8():
    c = coefficients(P)
    state = [0.1, 0.2, 0.3, 0.4, -0.5, 0.6, 0.2, -0.3, 0.7, 0.5, -0.4, 0.3]
    u = (5.0, 0.01, -0.02, 0.003)
    dist = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    om = 12.0
    d = derivatives(c, P.mass, P.gravity, state, u, dist, om, SCALAR)
    phi, th, psi = state[6:9]
    p, q, r = state[9:12]
    vx = (math.cos(phi) * math.sin(th) * math.cos(psi) + math.sin(phi) * math.sin(psi)) * u[0] / P.mass
    vy = (math.cos(phi) * math.sin(th) * math.sin(psi) - math.sin(phi) * math.cos(psi)) * u[0] / P.mass
    vz = -P.gravity + math.cos(phi) * math.cos(th) * u[0] / P.mass
    assert d[:3] == state[3:6]
    assert d[3] == pytest.approx(c.b1 * state[3] + vx + dist[0], rel=1e-14)
    assert d[4] == pytest.approx(c.b2 * state[4] + vy + dist[1], rel=1e-14)
    assert d[5] == pytest.approx(c.b3 * state[5] + vz + dist[2], rel=1e-14)
    assert d[6:9] == state[9:12]
    # eqs (4)-(6), signed drag (the default), b6 = -Jr Omega_r / Ix, b9 = +Jr Omega_r / Iy, a3 u4
    Ix, Iy, Iz, Jr = P.inertia_x, P.inertia_y, P.inertia_z, P.rotor_inertia
    phi_dd = (-P.drag_roll / Ix * p * abs(p) + (Iy - Iz) / Ix * r * q - Jr * om / Ix * q
              + P.arm_length / Ix * u[1] + dist[3])
    th_dd = (-P.drag_pitch / Iy * q * abs(q) + (Iz - Ix) / Iy * r * p + Jr * om / Iy * p
             + P.arm_length / Iy * u[2] + dist[4])
    psi_dd = -P.drag_yaw / Iz * r * abs(r) + (Ix - Iy) / Iz * p * q + u[3] / Iz + dist[5]
    assert d[9] == pytest.approx(phi_dd, rel=1e-13)
    assert d[10] == pytest.approx(th_dd, rel=1e-13)
    assert d[11] == pytest.approx(psi_dd, rel=1e-13)


# Eqs (9)-(11): inversion of eq (8) -------------------------------------------------------------------
# A local copy of the paper's eqs (9)-(11) checks the plant's eq (8) against the paper alone; the test
# after it checks the shared quad_attitude_ctrl.mapping.thrust_and_attitude (with its limits out of the
# way) against the plant, and is skipped where that package is not importable.

def _thrust_and_attitude(vx, vy, vz, psi_d, m, g):
    u1 = m * math.sqrt(vx * vx + vy * vy + (vz + g) ** 2)  # (9)
    theta_d = math.atan((math.cos(psi_d) * vx + math.sin(psi_d) * vy) / (vz + g))  # (11)
    phi_d = math.atan(math.cos(theta_d) * (math.sin(psi_d) * vx - math.cos(psi_d) * vy) / (vz + g))  # (10)
    return u1, phi_d, theta_d


def _eq8(phi, theta, psi, u1, m, g, vy_sign=-1.0):
    cphi, sphi, cth, sth, cpsi, spsi = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                        math.cos(psi), math.sin(psi))
    return ((cphi * sth * cpsi + sphi * spsi) * u1 / m,
            (cphi * sth * spsi + vy_sign * sphi * cpsi) * u1 / m,
            -g + cphi * cth * u1 / m)


@settings(max_examples=300, deadline=None)
@given(vx=st.floats(-20.0, 20.0), vy=st.floats(-20.0, 20.0), vz=st.floats(-P.gravity + 0.5, 20.0),
       psi=st.floats(-math.pi, math.pi))
def test_eq_9_to_11_invert_eq_8(vx, vy, vz, psi):
    u1, phi, theta = _thrust_and_attitude(vx, vy, vz, psi, P.mass, P.gravity)
    back = _eq8(phi, theta, psi, u1, P.mass, P.gravity)
    assert back == pytest.approx((vx, vy, vz), abs=1e-9)
    # the plant's own eq (8) (inside derivatives) agrees
    c = coefficients(dataclasses.replace(P, drag_x=0.0, drag_y=0.0, drag_z=0.0))
    d = derivatives(c, P.mass, P.gravity, [0.0] * 6 + [phi, theta, psi, 0.0, 0.0, 0.0], (u1, 0.0, 0.0, 0.0),
                    (0.0,) * 6, 0.0, SCALAR)
    assert d[3:6] == pytest.approx([vx, vy, vz], abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(vx=st.floats(-20.0, 20.0), vy=st.floats(-20.0, 20.0), vz=st.floats(-P.gravity + 0.5, 20.0),
       psi=st.floats(-math.pi, math.pi))
def test_shared_mapping_inverts_the_plants_eq_8(vx, vy, vz, psi):
    mapping = pytest.importorskip("quad_attitude_ctrl.mapping")
    limits = mapping.MappingLimits(vz_min=-P.gravity + 0.1, vz_max=1e3, max_tilt=1.5707,
                                   tilt_reference="vertical")  # inactive here; eqs (9)-(11) as printed
    u1, phi, theta, *_ = mapping.thrust_and_attitude(P.mass, P.gravity, vx, vy, vz, psi, limits, SCALAR)
    c = coefficients(dataclasses.replace(P, drag_x=0.0, drag_y=0.0, drag_z=0.0))
    d = derivatives(c, P.mass, P.gravity, [0.0] * 6 + [phi, theta, psi, 0.0, 0.0, 0.0], (u1, 0.0, 0.0, 0.0),
                    (0.0,) * 6, 0.0, SCALAR)
    assert d[3:6] == pytest.approx([vx, vy, vz], abs=1e-9)


def test_printed_plus_sign_in_vy_does_not_invert():
    # The paper prints "+ s(phi) c(psi)" in Vy; eq (10) is only consistent with "-".
    vx, vy, vz, psi = 1.0, 2.0, 0.5, 0.3
    u1, phi, theta = _thrust_and_attitude(vx, vy, vz, psi, P.mass, P.gravity)
    printed = _eq8(phi, theta, psi, u1, P.mass, P.gravity, vy_sign=+1.0)
    assert abs(printed[1] - vy) > 0.1


# Mixer and saturation --------------------------------------------------------------------------------

@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1000.0**2), min_size=4, max_size=4))
def test_mixer_round_trip(w_sq):
    u = mix(P, *w_sq)
    back = rotor_speeds_squared(P, *u)
    assert back == pytest.approx(w_sq, abs=1e-9 * 1000.0**2)
    plant = QuadrotorPlant(P, None, SCALAR, rotor_speed_max=1000.0 * (1 + 1e-9))
    applied = plant.apply_actuators(*u)
    assert applied == pytest.approx(u, rel=1e-9, abs=1e-9)


def test_feasible_command_is_applied_unchanged():
    plant = QuadrotorPlant(P, None, SCALAR)
    u = (HOVER, 0.01, -0.02, 1e-3)
    plant.step(0.0, 1e-3, *u)
    assert plant.applied_inputs == pytest.approx(u, rel=1e-12, abs=1e-15)
    assert plant.saturated is False and plant.saturated_rotors == (False,) * 4
    w = plant.rotor_speeds
    # Net rotor spin about +z: rotors 1 and 3 spin about -z for this mixer (docs/paper-notes.md, M7).
    assert plant.omega_r == pytest.approx(-w[0] + w[1] - w[2] + w[3], rel=1e-12)


def test_rotor_saturation_clips_and_reports():
    wmax = 300.0
    plant = QuadrotorPlant(P, None, SCALAR, rotor_speed_max=wmax)
    # too much thrust: every rotor clips at wmax
    plant.step(0.0, 1e-3, 10 * HOVER, 0.0, 0.0, 0.0)
    assert plant.saturated and all(plant.saturated_rotors)
    assert plant.rotor_speeds == pytest.approx((wmax,) * 4)
    assert plant.applied_inputs[0] == pytest.approx(4 * P.thrust_factor * wmax**2)
    assert plant.commanded_inputs[0] == 10 * HOVER
    # a roll torque beyond what hover thrust allows: rotor 1 would need w1^2 < 0 and clips at 0
    u2 = 0.6 * HOVER  # w1^2 = (0.5 - 0.6) HOVER/(2 Kp) < 0; w3^2 = 1.1 HOVER/(2 Kp) < 300^2
    plant.step(1e-3, 1e-3, HOVER, u2, 0.0, 0.0)
    assert plant.saturated_rotors == (True, False, False, False)
    assert plant.rotor_speeds_sq[0] == 0.0
    assert plant.applied_inputs[1] < u2
    # back to a feasible command: the flag clears
    plant.step(2e-3, 1e-3, HOVER, 0.0, 0.0, 0.0)
    assert not plant.saturated


def test_rotor_saturation_batch_flags_per_member():
    plant = QuadrotorPlant(P, None, ARRAY, rotor_speed_max=300.0, state0=[np.zeros(3)] * 12)
    plant.step(0.0, 1e-3, np.array([HOVER, 10 * HOVER, 0.0]), 0.0, 0.0, 0.0)
    assert plant.saturated.tolist() == [False, True, False]
    assert plant.rotor_speeds[0][1] == pytest.approx(300.0)


def test_nan_command_is_reported():
    plant = QuadrotorPlant(P, None, SCALAR)
    plant.step(0.0, 1e-3, float("nan"), 0.0, 0.0, 0.0)
    assert plant.saturated
    assert check_limits(plant.state, PlantLimits()) == "non_finite_state"


# Integration ------------------------------------------------------------------------------------------

def _smooth_case(substeps, ops=SCALAR, params=None):
    # "printed" (w^2) drag is smooth; signed w|w| is only C1 at w = 0, which would spoil the RK4 order.
    params = params or dataclasses.replace(P, drag_form="printed", drag_x=0.05, drag_y=0.05, drag_z=0.05)
    dist = Disturbance(amplitude=(2.0, 1.0, 0.5, 3.0, 2.0, 1.0), frequency_rad_s=(0.8, 2.0, 3.0, 1.5, 2.5, 4.0),
                       phase_rad=(0.0, 0.3, 0.6, 0.9, 1.2, 1.5))
    state0 = [0.1, -0.2, 0.3, 0.2, 0.1, -0.3, 0.1, -0.2, 0.3, 0.5, -0.4, 0.6]
    plant = QuadrotorPlant(params, dist, ops, substeps=substeps, state0=state0)
    # one 1 s tick: command held, disturbance evaluated at every stage time
    return plant.step(0.0, 1.0, HOVER * 1.05, 1e-3, -2e-3, 1e-4)


def test_rk4_is_fourth_order():
    ref = _smooth_case(1024)
    errors = []
    for n in (16, 32, 64):
        s = _smooth_case(n)
        errors.append(max(abs(a - b) for a, b in zip(s, ref)))
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    assert errors[0] > 1e-9  # well above round-off, so the ratio means something
    for r in ratios:
        assert 13.0 < r < 19.0, (errors, ratios)


def test_disturbance_is_integrated_at_stage_times():
    # z'' = 2 sin(0.8 t) with no drag and hover thrust: z' = 2.5 (1 - cos 0.8 t), z = 2.5 t - 3.125 sin 0.8 t.
    # Holding D over a tick (zero-order hold) would be off by O(dt).
    params = dataclasses.replace(P, drag_z=0.0)
    dist = Disturbance(amplitude=(0.0, 0.0, 2.0, 0.0, 0.0, 0.0))
    plant = QuadrotorPlant(params, dist, SCALAR)
    dt = 0.01
    for k in range(300):
        plant.step(k * dt, dt, HOVER, 0.0, 0.0, 0.0)
        assert plant.disturbance_value[2] == pytest.approx(2.0 * math.sin(0.8 * k * dt), abs=1e-15)
    t = 3.0
    assert plant.state[VZ] == pytest.approx(2.5 * (1 - math.cos(0.8 * t)), abs=1e-9)
    assert plant.state[Z] == pytest.approx(2.5 * t - 3.125 * math.sin(0.8 * t), abs=1e-9)


def test_scalar_and_array_backends_agree_on_a_batch_of_three():
    mass = np.array([0.8, 1.0, 1.3])
    inertia = np.array([1.2, 0.9, 1.0])
    drag = np.array([1.0, 5.0, 0.5])
    batch_params = P.scaled(mass_scale=mass, inertia_scale=inertia, drag_scale=drag)
    dist_args = dict(gust_rms=(0.3, 0.2, 0.1, 0.5, 0.4, 0.2), gust_seed=7)
    batch = QuadrotorPlant(batch_params, Disturbance(**dist_args, batch_size=3), ARRAY, substeps=2,
                           state0=[0.001] * 12)
    singles = [QuadrotorPlant(P.scaled(mass[m], inertia[m], drag[m]), Disturbance(**dist_args, gust_member=m),
                              SCALAR, substeps=2, state0=[0.001] * 12) for m in range(3)]
    dt = 2e-3
    for k in range(500):
        t = k * dt
        # a command that varies per member and over time, with rotor 1 saturating for member 2 at times
        u1 = HOVER * np.array([1.0, 1.1, 0.9]) * (1 + 0.1 * math.sin(3 * t))
        u2 = np.array([1e-3, -2e-3, 0.05 * math.sin(t)])
        u3 = np.array([-1e-3, 2e-3, 1e-3])
        u4 = np.array([1e-4, 0.0, -1e-4])
        batch.step(t, dt, u1, u2, u3, u4)
        for m, s in enumerate(singles):
            s.step(t, dt, float(u1[m]), float(u2[m]), float(u3[m]), float(u4[m]))
    assert batch.state[0].shape == (3,)
    for m, s in enumerate(singles):
        for i in range(STATE_SIZE):
            assert batch.state[i][m] == pytest.approx(s.state[i], rel=1e-12, abs=1e-14), (m, STATE_NAMES[i])
        assert bool(batch.saturated[m]) == s.saturated
    assert any(s.state[PHI] != singles[0].state[PHI] for s in singles[1:])  # the members really differ


# Disturbances ----------------------------------------------------------------------------------------

def test_paper_disturbance_is_2_sin_0_8_t():
    d = Disturbance.paper()
    for t in np.linspace(0.0, 15.0, 31):
        assert d.evaluate(float(t)) == pytest.approx((2.0 * math.sin(0.8 * t),) * 6, abs=1e-15)
    db = Disturbance.paper(batch_size=4)
    assert np.all(np.asarray(db.evaluate(1.3)) == pytest.approx(2.0 * math.sin(0.8 * 1.3)))
    assert Disturbance.none().evaluate(2.0) == (0.0,) * 6


@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_gust_rms_and_reproducibility(seed):
    rms = (0.5, 1.0, 0.2, 2.0, 0.1, 0.7)
    d = Disturbance(amplitude=(0.0,) * 6, gust_rms=rms, gust_seed=seed, gust_components=8)
    t = np.arange(0.0, 4000.0, 0.05)
    g = d.gust(t)
    for axis in range(6):
        measured = float(np.sqrt(np.mean(g[axis] ** 2)))
        assert measured == pytest.approx(rms[axis], rel=0.05)
    # evaluate() (the scalar path the plant calls) is the same function
    for tk in (0.0, 1.7, 123.4):
        assert d.evaluate(tk) == pytest.approx([float(np.asarray(v)) for v in d.gust(tk)], abs=1e-12)
    # same seed, same gust; another seed, another gust; band respected
    again = Disturbance(amplitude=(0.0,) * 6, gust_rms=rms, gust_seed=seed)
    other = Disturbance(amplitude=(0.0,) * 6, gust_rms=rms, gust_seed=seed + 1)
    assert again.evaluate(3.21) == d.evaluate(3.21)
    assert other.evaluate(3.21) != d.evaluate(3.21)
    f = d.gust_omega / (2 * math.pi)
    assert np.all((f >= 0.05) & (f <= 1.0))


def test_gust_batch_members_are_independent_and_reproducible():
    rms = (0.5,) * 6
    db = Disturbance(amplitude=(0.0,) * 6, gust_rms=rms, gust_seed=3, batch_size=50)
    vals = np.array(db.evaluate(2.5))  # (6, 50)
    assert vals.shape == (6, 50)
    assert len(np.unique(np.round(vals[0], 12))) == 50
    for m in (0, 17, 49):
        single = Disturbance(amplitude=(0.0,) * 6, gust_rms=rms, gust_seed=3, gust_member=m)
        assert vals[:, m] == pytest.approx(single.evaluate(2.5), abs=1e-13)
    again = Disturbance(amplitude=(0.0,) * 6, gust_rms=rms, gust_seed=3, batch_size=50)
    assert np.array_equal(np.array(again.evaluate(2.5)), vals)
    # changing one axis's rms does not change another axis's realisation
    changed = Disturbance(amplitude=(0.0,) * 6, gust_rms=(0.5, 0.0, 0.5, 0.5, 0.5, 0.5), gust_seed=3, batch_size=50)
    assert np.array_equal(changed.evaluate(2.5)[0], vals[0])
    assert changed.evaluate(2.5)[1] == 0.0


# Limits ----------------------------------------------------------------------------------------------

def test_check_limits_scalar_and_batch():
    lim = PlantLimits(max_tilt_rad=1.0, max_abs_position_m=10.0, max_rate_rad_s=5.0, max_speed_m_s=3.0)
    ok = [0.0] * 12

    def with_values(**changes):
        state = list(ok)
        for index, value in changes.items():
            state[int(index[1:])] = value
        return state

    tilted = with_values(i6=0.8, i7=0.8)  # phi = theta = 0.8: acos(cos^2 0.8) = 1.08 > 1, each angle < 1
    far = with_values(i2=-10.5)
    spinning = with_values(i11=-6.0)
    fast = with_values(i3=2.5, i4=2.0)  # |v| = 3.2 > 3; each component < 3
    broken = with_values(i7=float("nan"), i2=100.0)  # non-finite wins over the position limit
    cases = [(ok, None), (tilted, "tilt_limit"), (far, "position_limit"), (spinning, "rate_limit"),
             (fast, "speed_limit"), (broken, "non_finite_state")]
    for state, expected in cases:
        assert check_limits(state, lim, SCALAR) == expected
    batch = [np.array([c[0][i] for c in cases]) for i in range(12)]
    codes = check_limits(batch, lim, ARRAY)
    assert [status_name(c) for c in codes] == [e for _, e in cases]


# Parameters and config --------------------------------------------------------------------------------

def _model_values():
    return {f"model.{f.name}": getattr(P, f.name) for f in dataclasses.fields(QuadrotorParams)}


def _plant_values():
    return read_parameter_file(CONFIG / "plant.yaml")["plant"]


def test_plant_yaml_is_the_paper_scenario():
    v = PLANT_SCHEMA.validate(_plant_values())
    assert v["initial_state"] == [0.001] * 12 and v["duration_s"] == 15.0
    assert v["disturbance.amplitude"] == [2.0] * 6 and v["disturbance.frequency_rad_s"] == [0.8] * 6
    plant = plant_from_params({**v, **_model_values(), "timing.inner_rate_hz": 500.0,
                               "timing.outer_rate_hz": 100.0})
    assert plant.state == [0.001] * 12 and plant.substeps == v["physics_substeps"]
    assert plant.params == P  # scales 1.0: the true plant is the nominal model
    assert disturbance_from_params(v).evaluate(1.0) == pytest.approx((2 * math.sin(0.8),) * 6)
    assert limits_from_params(v).max_tilt_rad == 1.4
    assert set(PLANT_NODE_SCHEMA.names) == set(SHARED_SCHEMA.names) | set(PLANT_SCHEMA.names)


def test_plant_node_parameters_with_common_yaml():
    common = CONFIG / "common.yaml"
    if not common.exists():
        pytest.skip("config/common.yaml (the shared model.*/timing.* file) not written yet")
    values = load_node_parameters([common, CONFIG / "plant.yaml"], "plant", PLANT_NODE_SCHEMA)
    plant = plant_from_params(values)
    assert plant.params == P.scaled()  # common.yaml holds the notes' parameter set, scales are 1.0


def test_plant_params_uncertainty_and_batch_builder():
    v = PLANT_SCHEMA.validate(_plant_values())
    v = {**v, **_model_values(), "uncertainty.mass_scale": 1.2, "uncertainty.drag_scale": 2.0}
    plant = plant_from_params(v)
    assert plant.params.mass == pytest.approx(1.2 * P.mass) and plant.params.drag_z == pytest.approx(2 * P.drag_z)
    assert plant.params.inertia_x == P.inertia_x
    batch = plant_from_params(v, ARRAY, batch_size=5)
    assert batch.state[0].shape == (5,)


@pytest.mark.parametrize("name, value", [
    ("gust.band_hz", [1.0, 0.5]),
    ("initial_state", [0.0] * 11),
    ("physics_substeps", 0),
    ("uncertainty.mass_scale", 0.0),
    ("uncertainty.inertia_scale", 11.0),
    ("gust.rms", [-0.1, 0, 0, 0, 0, 0]),
    ("limits.max_tilt_rad", 4.0),
])
def test_plant_params_reject_bad_values(name, value):
    values = _plant_values()
    values[name] = value
    with pytest.raises(ParameterError) as err:
        PLANT_SCHEMA.validate(values)
    assert err.value.param == name


# Motor lag ---------------------------------------------------------------------------------------------

def test_lagging_rotors_start_at_hover_and_keep_a_hover_equilibrium():
    plant = QuadrotorPlant(P, None, SCALAR, time_constant=0.05)
    hover_speed = math.sqrt(HOVER / (4 * P.thrust_factor))
    assert plant.rotor_speeds == pytest.approx((hover_speed,) * 4, rel=1e-15)
    assert plant.applied_inputs == pytest.approx((HOVER, 0.0, 0.0, 0.0), rel=1e-12, abs=1e-15)
    state = run(plant, (HOVER, 0.0, 0.0, 0.0), 2.0, 0.002)
    assert max(abs(v) for v in state) < 1e-9


def test_rotor_speeds_follow_the_command_exponentially_and_inputs_lag_behind():
    tau, dt = 0.04, 0.002
    plant = QuadrotorPlant(P, None, SCALAR, time_constant=tau)
    start = plant.rotor_speeds[0]
    command = (1.5 * HOVER, 0.0, 0.0, 0.0)
    target = math.sqrt(1.5 * HOVER / (4 * P.thrust_factor))
    for k in range(1, 26):
        plant.step((k - 1) * dt, dt, *command)
        expected = target + (start - target) * math.exp(-k * dt / tau)
        assert plant.rotor_speeds == pytest.approx((expected,) * 4, rel=1e-12)
    assert plant.applied_inputs[0] < command[0]  # the thrust has not caught up after 1.25 tau
    # The vehicle climbs more slowly than with instantaneous rotors.
    instantaneous = QuadrotorPlant(P, None, SCALAR)
    run(instantaneous, command, 0.05, dt)
    assert 0.0 < plant.state[VZ] < instantaneous.state[VZ]


def test_the_lagging_command_is_clipped_before_the_lag():
    plant = QuadrotorPlant(P, None, SCALAR, rotor_speed_max=300.0, time_constant=0.01)
    for k in range(200):
        plant.step(k * 0.002, 0.002, 100.0, 0.0, 0.0, 0.0)  # far beyond 4 rotors at 300 rad/s
    assert plant.saturated and plant.rotor_speeds == pytest.approx((300.0,) * 4, rel=1e-12)


def test_a_short_time_constant_approaches_instantaneous_rotors():
    lagging = QuadrotorPlant(P, None, SCALAR, time_constant=1e-5)
    instantaneous = QuadrotorPlant(P, None, SCALAR)
    u = (1.2 * HOVER, 0.01, -0.02, 0.001)
    a, b = run(lagging, u, 0.5, 0.002), run(instantaneous, u, 0.5, 0.002)
    # Only the first RK4 stage of the first tick still sees the hover speeds the rotors started at.
    assert a == pytest.approx(b, rel=1e-2, abs=1e-6)
    assert lagging.rotor_speeds == pytest.approx(instantaneous.rotor_speeds, rel=1e-14)


def test_lagging_batch_members_match_single_runs():
    taus = 0.03
    batch = QuadrotorPlant(P, None, ARRAY, time_constant=taus, state0=[np.zeros(3)] * 12)
    commands = np.array([0.8, 1.0, 1.3]) * HOVER
    singles = [QuadrotorPlant(P, None, SCALAR, time_constant=taus) for _ in commands]
    for k in range(100):
        batch.step(k * 0.002, 0.002, commands, 0.01, 0.0, -0.002)
        for plant, u1 in zip(singles, commands):
            plant.step(k * 0.002, 0.002, float(u1), 0.01, 0.0, -0.002)
    for m, plant in enumerate(singles):
        assert [float(v[m]) for v in batch.state] == pytest.approx(plant.state, rel=1e-12, abs=1e-15)


def test_bad_time_constants_are_refused():
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match="time_constant"):
            QuadrotorPlant(P, None, SCALAR, time_constant=bad)
