"""Tests of the RotorPy plant (quad_plant.rotorpy_plant): the mapping of this project's vehicle onto RotorPy's
Multirotor, the frame conversions, the disturbance and gyroscopic entry, the motors, failures, parameters."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from quad_common.frames import body_rates_to_euler_rates, rotation_matrix, world_to_body
from quad_common.mathops import ARRAY
from quad_common.model import QuadrotorParams, coefficients, mix, rotational_drift
from quad_common.params import ParameterError, load_node_parameters
from quad_plant.disturbances import Disturbance
from quad_plant.dynamics import PlantLimits, QuadrotorPlant, check_limits
from quad_plant.params import PLANT_NODE_SCHEMA, plant_from_params
from quad_plant.rotorpy_plant import (
    RotorPyPlant,
    from_rotorpy_state,
    hover_rotor_speed,
    to_rotorpy_state,
)

P = QuadrotorParams()
CONFIG = Path(__file__).resolve().parents[2] / "quad_bringup" / "config"
HOVER = P.mass * P.gravity
DT = 0.002
TIGHT = {"rtol": 1e-12, "atol": 1e-14}


def _rigid(**kwargs) -> RotorPyPlant:
    """RotorPy's rigid body alone: no rotor drag, instantaneous rotors, tight tolerances."""
    return RotorPyPlant(P, None, motor_time_constant=0.0, aero=False, **TIGHT, **kwargs)


def _derivative(plant: RotorPyPlant, state, rotor_speeds, disturbance):
    s = np.concatenate([v for v in to_rotorpy_state(state, rotor_speeds).values()])
    return plant.vehicle.derivative(s, np.asarray(rotor_speeds, dtype=float), disturbance)


# The vehicle -----------------------------------------------------------------------------------------

@given(st.lists(st.floats(0.0, 1e6), min_size=4, max_size=4))
@settings(max_examples=50, deadline=None)
def test_rotorpy_allocation_is_the_papers_mixer(w_sq):
    """RotorPy's thrust-and-moments matrix for the '+' layout is eq 7: (u1, l u2, l u3, u4)."""
    vehicle = _rigid().vehicle
    u1, u2, u3, u4 = mix(P, *w_sq)
    tm = vehicle.f_to_TM @ (P.thrust_factor * np.array(w_sq))
    scale = max(1.0, abs(u1))
    assert tm == pytest.approx([u1, P.arm_length * u2, P.arm_length * u3, u4], abs=1e-12 * scale)


@pytest.mark.parametrize("motor_time_constant, aero", [(0.005, True), (0.0, False)])
def test_hover_holds_at_the_paper_models_rotor_speed(motor_time_constant, aero):
    paper = QuadrotorPlant(P, None)
    rotorpy = RotorPyPlant(P, None, motor_time_constant=motor_time_constant, aero=aero)
    for k in range(250):  # 0.5 s
        paper.step(k * DT, DT, HOVER, 0.0, 0.0, 0.0)
        rotorpy.step(k * DT, DT, HOVER, 0.0, 0.0, 0.0)
    assert rotorpy.rotor_speeds == pytest.approx(paper.rotor_speeds, rel=1e-12)
    assert paper.rotor_speeds[0] == pytest.approx(hover_rotor_speed(P), rel=1e-12)
    assert max(abs(v) for v in rotorpy.state) < 1e-12
    assert rotorpy.applied_inputs == pytest.approx((HOVER, 0.0, 0.0, 0.0), abs=1e-12)
    assert not rotorpy.saturated and rotorpy.omega_r == pytest.approx(0.0, abs=1e-9)
    assert rotorpy.specific_force((0.0,) * 6) == pytest.approx((0.0, 0.0, P.gravity), abs=1e-12)


@pytest.mark.parametrize("axis, command", [
    ("yaw", (HOVER, 0.0, 0.0, 1e-3)),
    ("roll", (HOVER, 1e-2, 0.0, 0.0)),
    ("thrust", (1.1 * HOVER, 0.0, 0.0, 0.0)),
])
def test_single_axis_inputs_give_the_paper_models_accelerations_at_hover(axis, command):
    """From level hover at rest, with RotorPy's drag and motor lag off (and the paper model's drag off),
    one tick of a pure yaw torque, roll torque or thrust step moves both models alike. Their difference
    is second order in the motion (body rates vs Euler rates, cross-couplings), which a single-axis
    motion from rest does not excite: they agree to round-off and tolerance."""
    paper = QuadrotorPlant(P.scaled(drag_scale=0.0), None)
    rotorpy = _rigid()
    paper.step(0.0, DT, *command)
    rotorpy.step(0.0, DT, *command)
    response = np.array(paper.state)
    assert np.max(np.abs(response)) > 1e-5  # it did move
    assert np.array(rotorpy.state) == pytest.approx(response, rel=1e-9, abs=1e-9 * np.max(np.abs(response)))
    expected = {"yaw": (11, command[3] / P.inertia_z), "roll": (9, P.arm_length * command[1] / P.inertia_x),
                "thrust": (5, command[0] / P.mass - P.gravity)}[axis]
    index, acceleration = expected
    assert rotorpy.state[index] == pytest.approx(acceleration * DT, rel=1e-9)


def test_a_rigid_body_couples_what_the_paper_model_keeps_apart():
    """Off level, a pitch torque also turns the yaw Euler angle (eta'' = W^-1 I^-1 tau): RotorPy gives
    the rigid body's theta'' = a2 u3 cos(phi), psi'' = a2 u3 sin(phi) / cos(theta), where the paper's
    eqs (5)-(6) give a2 u3 and 0."""
    phi, theta, u3, dt = 0.3, 0.2, 0.01, 1e-4
    plant = RotorPyPlant(QuadrotorParams(rotor_inertia=0.0), None, motor_time_constant=0.0, aero=False, **TIGHT)
    plant.reset([0.0] * 6 + [phi, theta, 0.0] + [0.0] * 3)
    plant.step(0.0, dt, HOVER, 0.0, u3, 0.0)
    a2 = P.arm_length / P.inertia_y
    assert plant.state[10] / dt == pytest.approx(a2 * u3 * math.cos(phi), rel=1e-6)
    assert plant.state[11] / dt == pytest.approx(a2 * u3 * math.sin(phi) / math.cos(theta), rel=1e-6)


# Frames ------------------------------------------------------------------------------------------------

_angle = st.floats(-1.4, 1.4)
_value = st.floats(-10.0, 10.0)


@given(st.lists(_value, min_size=6, max_size=6), _angle, _angle, st.floats(-3.1, 3.1),
       st.lists(_value, min_size=3, max_size=3))
@settings(max_examples=100, deadline=None)
def test_state_conversions_round_trip(position_velocity, phi, theta, psi, euler_rates):
    state = [*position_velocity, phi, theta, psi, *euler_rates]
    rp = to_rotorpy_state(state, (200.0,) * 4)
    back = from_rotorpy_state(rp)
    assert back == pytest.approx(state, rel=1e-9, abs=1e-9)
    # RotorPy's quaternion convention (scipy's, (x, y, z, w)) rotates body to world as frames does.
    assert Rotation.from_quat(rp["q"]).as_matrix() == pytest.approx(np.array(rotation_matrix(phi, theta, psi)),
                                                                    abs=1e-12)
    assert np.linalg.norm(rp["q"]) == pytest.approx(1.0, abs=1e-12)


@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1),
       st.lists(_value, min_size=3, max_size=3))
@settings(max_examples=100, deadline=None)
def test_rotorpy_state_round_trips_through_the_paper_state(q, body_rates):
    q = np.array(q) / np.linalg.norm(q)
    rotation = Rotation.from_quat(q)
    if abs(rotation.as_matrix()[2, 0]) > 0.98:  # too close to theta = +-pi/2, where Euler rates are singular
        return
    rp = {"x": np.array([1.0, 2.0, 3.0]), "v": np.array([0.1, 0.2, 0.3]), "q": q, "w": np.array(body_rates),
          "wind": np.zeros(3), "rotor_speeds": np.full(4, 200.0)}
    again = to_rotorpy_state(from_rotorpy_state(rp), rp["rotor_speeds"])
    assert np.allclose(again["q"], q, atol=1e-12) or np.allclose(again["q"], -q, atol=1e-12)  # q ~ -q
    assert again["w"] == pytest.approx(body_rates, abs=1e-9)
    assert np.array_equal(again["x"], rp["x"]) and np.array_equal(again["v"], rp["v"])


# Disturbance and rotor inertia --------------------------------------------------------------------------

def test_the_disturbance_adds_exactly_the_papers_accelerations():
    """D on x, y, z as world accelerations, D on phi, theta, psi as Euler-angle accelerations, at a tilted,
    rotating state: the external force and torque change v' by (Dx, Dy, Dz) and W^-1 omega' by
    (Dphi, Dtheta, Dpsi)."""
    plant = RotorPyPlant(P, None)
    state = [0.1, -0.2, 0.3, 0.5, -0.4, 0.2, 0.4, -0.3, 1.0, 0.7, -1.1, 0.5]
    speeds = (190.0, 210.0, 205.0, 195.0)
    d = (1.5, -2.0, 0.7, 2.0, -1.3, 0.9)
    with_d = _derivative(plant, state, speeds, d)
    without = _derivative(plant, state, speeds, (0.0,) * 6)
    assert with_d[3:6] - without[3:6] == pytest.approx(d[:3], abs=1e-12)
    euler = body_rates_to_euler_rates(state[6], state[7], *(with_d[10:13] - without[10:13]))
    assert euler == pytest.approx(d[3:], abs=1e-12)
    assert np.array_equal(with_d[16:], without[16:])  # the rotors do not feel it


def test_the_gyroscopic_moment_is_the_papers_b6_b9_terms():
    """At level attitude, the rotors' gyroscopic moment changes p', q' by the paper's b6 theta' and
    b9 phi' (quad_common.model.rotational_drift) for the same Omega_r."""
    p, q = 0.8, -0.6
    state = [0.0] * 9 + [p, q, 0.0]
    speeds = (180.0, 230.0, 190.0, 215.0)  # Omega_r = -w1 + w2 - w3 + w4 = 75 rad/s
    omega_r = -speeds[0] + speeds[1] - speeds[2] + speeds[3]
    with_jr = _derivative(RotorPyPlant(P, None, aero=False), state, speeds, (0.0,) * 6)
    without = _derivative(RotorPyPlant(QuadrotorParams(rotor_inertia=0.0), None, aero=False), state, speeds,
                          (0.0,) * 6)
    c = coefficients(P)
    gyro = [a - b for a, b in zip(rotational_drift(c, p, q, 0.0, omega_r), rotational_drift(c, p, q, 0.0, 0.0))]
    assert with_jr[10:13] - without[10:13] == pytest.approx(gyro, rel=1e-12, abs=1e-15)
    assert abs(gyro[0]) > 1e-3 and abs(gyro[1]) > 1e-3


def test_a_time_varying_disturbance_is_evaluated_inside_the_tick():
    """The paper's D(t) = 2 sin(0.8 t) on z over 1 s at hover: vz follows its integral (2.5 (1 - cos 0.8 t)),
    which a disturbance held over each tick would miss by about D' dt / 2 per tick."""
    dist = Disturbance(amplitude=(0.0, 0.0, 2.0, 0.0, 0.0, 0.0))
    plant = RotorPyPlant(P, dist, motor_time_constant=0.0, aero=False, **TIGHT)
    for k in range(500):
        plant.step(k * DT, DT, HOVER, 0.0, 0.0, 0.0)
        assert plant.disturbance_value[2] == pytest.approx(2.0 * math.sin(0.8 * k * DT), abs=1e-15)
    assert plant.state[5] == pytest.approx(2.5 * (1.0 - math.cos(0.8)), rel=1e-9)


# Motors, saturation, failures ---------------------------------------------------------------------------

def test_motors_follow_their_first_order_lag():
    tau = 0.02
    plant = RotorPyPlant(P, None, motor_time_constant=tau, aero=False, rtol=1e-10, atol=1e-10)
    target = math.sqrt(1.2 * HOVER / (4 * P.thrust_factor))
    for k in range(10):
        plant.step(k * DT, DT, 1.2 * HOVER, 0.0, 0.0, 0.0)
    w0 = hover_rotor_speed(P)
    expected = target + (w0 - target) * math.exp(-10 * DT / tau)
    assert plant.rotor_speeds == pytest.approx((expected,) * 4, rel=1e-8)
    assert plant.applied_inputs[0] == pytest.approx(4 * P.thrust_factor * expected**2, rel=1e-8)
    assert plant.commanded_inputs[0] == 1.2 * HOVER and plant.applied_inputs[0] < 1.2 * HOVER


def test_one_time_constant_means_the_same_lag_on_both_plants():
    """plant.rotor.time_constant_s is the paper plant's exact first-order lag and RotorPy's tau_m: under the
    same commands (a step up, a roll torque, a saturating one) the rotor speeds agree to the integrator's
    tolerance, and both start at hover speed."""
    tau = 0.01
    paper = QuadrotorPlant(P, None, time_constant=tau)
    rotorpy = RotorPyPlant(P, None, motor_time_constant=tau, aero=False, rtol=1e-10, atol=1e-10)
    assert rotorpy.rotor_speeds == pytest.approx(paper.rotor_speeds, rel=1e-14)
    commands = [(1.3 * HOVER, 0.0, 0.0, 0.0)] * 10 + [(HOVER, 0.5, 0.0, 0.0)] * 10 + [(60 * HOVER, 0.0, 0.0, 0.0)] * 10
    for k, command in enumerate(commands):
        for plant in (paper, rotorpy):
            plant.step(k * DT, DT, *command)
        assert rotorpy.rotor_speeds == pytest.approx(paper.rotor_speeds, rel=1e-7), k
        assert rotorpy.saturated_rotors == paper.saturated_rotors
    assert paper.saturated and max(rotorpy.rotor_speeds) < P.rotor_speed_max  # lagging towards the limit


@pytest.mark.parametrize("tau", [0.0, 0.01])
def test_the_imu_reads_the_same_specific_force_on_both_plants(tau):
    """Without drag, an accelerometer reads the thrust of the rotor speeds the plant reports, over m, along
    body z, plus the disturbance force in body axes: so do RotorPy's body wrench and the paper plant's
    R^T (a + g e3), each at its own state, along a tilted, rotating flight, with and without motor lag."""
    params = QuadrotorParams(drag_x=0.0, drag_y=0.0, drag_z=0.0)
    dist = Disturbance(amplitude=(1.0, -2.0, 0.5, 0.0, 0.0, 0.0))
    paper = QuadrotorPlant(params, dist, time_constant=tau)
    rotorpy = RotorPyPlant(params, dist, motor_time_constant=tau, aero=False, rtol=1e-10, atol=1e-12)
    for plant in (paper, rotorpy):
        plant.reset([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2, -0.1, 0.3, 0.5, 0.2, -0.4])
    for k in range(20):
        d = dist.evaluate((k + 1) * DT)
        for plant in (paper, rotorpy):
            plant.step(k * DT, DT, 1.1 * HOVER, 0.05, -0.03, 0.002)
            thrust = params.thrust_factor * sum(plant.rotor_speeds_sq) / params.mass
            expected = np.array(world_to_body(rotation_matrix(*plant.state[6:9]), *d[:3])) + [0.0, 0.0, thrust]
            assert plant.specific_force(d) == pytest.approx(expected, rel=1e-12, abs=1e-12), (k, plant)
        assert rotorpy.specific_force(d) == pytest.approx(paper.specific_force(d), rel=1e-3, abs=1e-3)


def test_instantaneous_rotors_start_still_like_the_paper_plants():
    paper, rotorpy = QuadrotorPlant(P, None), RotorPyPlant(P, None, motor_time_constant=0.0)
    assert rotorpy.rotor_speeds == paper.rotor_speeds == (0.0,) * 4
    for plant in (paper, rotorpy):
        plant.step(0.0, DT, HOVER, 0.1, -0.1, 0.01)
    assert rotorpy.rotor_speeds == pytest.approx(paper.rotor_speeds, rel=1e-12)
    assert rotorpy.applied_inputs == pytest.approx(paper.applied_inputs, rel=1e-12, abs=1e-15)


def test_saturated_rotors_are_flagged_and_clipped():
    wmax = 300.0
    plant = RotorPyPlant(QuadrotorParams(rotor_speed_max=wmax), None, motor_time_constant=0.0, aero=False)
    plant.step(0.0, DT, 10 * HOVER, 0.0, 0.0, 0.0)
    assert plant.saturated and all(plant.saturated_rotors)
    assert plant.rotor_speeds == pytest.approx((wmax,) * 4)
    assert plant.applied_inputs[0] == pytest.approx(4 * P.thrust_factor * wmax**2)
    plant.step(DT, DT, HOVER, -2.6, 0.0, 0.0)  # rotor 3 would need a negative w^2
    assert plant.saturated_rotors == (False, False, True, False) and plant.rotor_speeds[2] == 0.0
    plant.step(2 * DT, DT, HOVER, 0.0, 0.0, 0.0)
    assert not plant.saturated


@pytest.mark.parametrize("command", [(math.nan, 0.0, 0.0, 0.0), (HOVER, math.inf, 0.0, 0.0)])
def test_a_non_finite_command_ends_with_the_paper_plants_status(command):
    plant = RotorPyPlant(P, Disturbance.paper())
    plant.step(0.0, DT, HOVER, 0.0, 0.0, 0.0)
    assert check_limits(plant.state, _limits()) is None
    plant.step(DT, DT, *command)
    assert all(math.isnan(v) for v in plant.state)
    assert check_limits(plant.state, _limits()) == "non_finite_state"
    assert plant.integration_error and plant.saturated


def test_a_diverging_vehicle_ends_with_a_limit_status():
    plant = RotorPyPlant(P, None)
    status = None
    for k in range(500):
        plant.step(k * DT, DT, HOVER, 0.05, 0.0, 0.0)  # a held roll torque: the vehicle tumbles
        status = check_limits(plant.state, _limits())
        if status is not None:
            break
    assert status in ("tilt_limit", "rate_limit")


def test_the_same_inputs_give_the_same_bits():
    runs = []
    for _ in range(2):
        plant = RotorPyPlant(P, Disturbance.paper())
        plant.reset([0.001] * 12)
        for k in range(50):
            plant.step(k * DT, DT, HOVER * (1 + 0.1 * math.sin(k)), 0.01 * math.cos(k), 0.02, 1e-4)
        runs.append(list(plant.state) + list(plant.rotor_speeds))
    assert runs[0] == runs[1]


# Parameters --------------------------------------------------------------------------------------------

def _limits():
    return PlantLimits()


def _values(**changes):
    """The shipped plant parameters (common.yaml + plant.yaml) on dynamics: rotorpy, with ``changes``."""
    values = load_node_parameters([CONFIG / "common.yaml", CONFIG / "plant.yaml"], "plant", PLANT_NODE_SCHEMA)
    return PLANT_NODE_SCHEMA.validate({**values, "dynamics": "rotorpy", **changes})


def test_the_factory_builds_the_plant_that_dynamics_names():
    values = _values(**{"uncertainty.mass_scale": 1.2, "rotor.time_constant_s": 0.01, "model.rotor_speed_max": 900.0})
    plant = plant_from_params(values)
    assert isinstance(plant, RotorPyPlant) and plant.state == pytest.approx([0.001] * 12, abs=1e-15)
    assert plant.params.mass == pytest.approx(1.2 * P.mass) and plant.vehicle.mass == plant.params.mass
    assert plant.vehicle.tau_m == 0.01 and plant.vehicle.aero and plant.vehicle.rotor_speed_max == 900.0
    assert plant.rotor_speeds == pytest.approx((hover_rotor_speed(plant.params),) * 4)
    four_hover = 4 * hover_rotor_speed(plant.params)
    assert plant.vehicle.k_d * four_hover == pytest.approx(P.drag_x) and plant.vehicle.k_z * four_hover == \
        pytest.approx(P.drag_z)
    assert isinstance(plant_from_params(_values(dynamics="paper")), QuadrotorPlant)
    with pytest.raises(ValueError, match="batch simulator steps the paper model only"):
        plant_from_params(values, ARRAY, batch_size=3)


@pytest.mark.parametrize("change, name, text", [
    ({"rotor.time_constant_s": 0.0005}, "rotor.time_constant_s", ">= 0.001"),
    ({"model.drag_y": 1e-3}, "dynamics", "model.drag_x == model.drag_y"),
    ({"rotorpy.integrator": "Euler"}, "rotorpy.integrator", "RK45"),
    ({"rotorpy.rtol": 0.0}, "rotorpy.rtol", "1.0), got 0.0"),
    ({"dynamics": "gazebo"}, "dynamics", "rotorpy"),
])
def test_bad_rotorpy_parameters_are_refused_by_name(change, name, text):
    with pytest.raises(ParameterError) as err:
        _values(**change)
    assert err.value.param == name and text in str(err.value)


def test_the_paper_dynamics_ignores_the_rotorpy_rules():
    """A mismatched drag pair is the paper model's business (it takes K_ax and K_ay apart)."""
    assert _values(dynamics="paper", **{"model.drag_y": 1e-3})["model.drag_y"] == 1e-3


def test_shipped_defaults():
    values = _values()
    assert values["rotor.time_constant_s"] == 0.0 and values["rotorpy.aero"] is True
    assert values["rotorpy.integrator"] == "RK45" and (values["rotorpy.rtol"], values["rotorpy.atol"]) == (1e-3, 1e-6)
    assert (CONFIG.parent / "scenarios" / "rotorpy.yaml").is_file()
