"""A second, independent plant: RotorPy's ``Multirotor`` flying this project's vehicle (``plant.dynamics: rotorpy``).

RotorPy (pip ``rotorpy``, a dependency, imported and not vendored) integrates a rigid body in a quaternion
and body rates, with first-order motors and rotor aerodynamics, driven here through its ``cmd_ctbm``
abstraction: a collective thrust and body moments, i.e. u1 and the torques (l u2, l u3, u4) that this
project's attitude controller sends. :class:`RotorPyPlant` steps it with the interface of
quad_plant.dynamics.QuadrotorPlant (``reset``, ``step``, ``state``, ``commanded_inputs``,
``applied_inputs``, ``rotor_speeds``, ``saturated``, ``disturbance_value``, ``specific_force``...), and
quad_plant.params.plant_from_params chooses between the two, so the plant node and the oracle see one
switch. No rclpy here.

Vehicle (:func:`vehicle_params`; ``params`` is the TRUE vehicle, the nominal one scaled by uncertainty.*):

* mass m, inertia diag(Ix, Iy, Iz), thrust factor Kp -> ``k_eta``, drag-torque factor Cd -> ``k_m``;
* arm length l -> rotor positions in the '+' layout that the corrected mixer (eq 7) implies: rotor 1 at
  (0, -l, 0), 2 at (l, 0, 0), 3 at (0, l, 0), 4 at (-l, 0, 0), drag-torque directions (+1, -1, +1, -1).
  RotorPy's allocation then equals eq 7: l u2 = l Kp (w3^2 - w1^2), l u3 = l Kp (w4^2 - w2^2),
  u4 = Cd (w1^2 - w2^2 + w3^2 - w4^2);
* rotor speeds clipped to [0, model.rotor_speed_max] (``params.rotor_speed_max``; RotorPy clips the
  commanded speeds, the paper plant clips w_i^2 to [0, max^2]: the same set);
* motors: RotorPy's first-order lag w_i' = (c_i - w_i) / tau_m with tau_m = ``motor_time_constant``
  (``plant.rotor.time_constant_s``: the paper plant's lag is the same equation, which it solves exactly
  while RotorPy integrates it with the rigid body, to the integrator's tolerance); 0 means instantaneous
  rotors, which RotorPy cannot take as tau_m (it divides by it): the rotor speeds are then set to the
  clipped commanded ones at the start of every step and tau_m = inf (their derivative is 0), and they start
  at 0 (no command applied yet), like the paper plant's. Lagging rotors start at the true vehicle's hover
  speed sqrt(m g / (4 Kp)), like the paper plant's;
* drag, with ``aero`` on: RotorPy's rotor drag H_i = -w_i diag(k_d, k_d, k_z) v_i (v_i the air velocity of
  hub i in the body frame, the body's velocity plus omega x r_i). k_d = K_ax / (4 w_h) and k_z =
  K_az / (4 w_h), with w_h the hover speed, so that at hover the four rotors drag the body by -K_a v like
  eqs (1)-(3). Parasitic drag, translational lift and blade flapping are 0 (the paper's vehicle has none);
  RotorPy takes one k_d for body x and y, so model.drag_x must equal model.drag_y (a validated rule).
  The paper's quadratic rotational drag (K_aphi, K_atheta, K_apsi) has no counterpart: RotorPy's body
  rates are damped only by the rotor drag and inflow (much less; docs/plant-models.md);
* gravity model.gravity (RotorPy's constructor fixes 9.81; the adapter sets its ``g`` and ``weight``);
* rotor inertia Jr: RotorPy has none. The spinning rotors' gyroscopic moment -omega x (Jr Omega_r e3),
  Omega_r = -w1 + w2 - w3 + w4 from RotorPy's own rotor speeds (the paper's b6, b9 terms), is added as
  an external body torque. The reaction torque of accelerating rotors (Jr Omega_r') is in neither model.

State (:func:`to_rotorpy_state`, :func:`from_rotorpy_state`, with quad_common.frames): RotorPy's position
and velocity are world-frame (z up) like the paper's; its quaternion (x, y, z, w) rotates body to world
like ``frames.euler_to_quaternion``; its ``w`` is the body rates (p, q, r). The paper's ZYX Euler angles
are ``frames.quaternion_to_euler(q)`` and its Euler-angle rates ``frames.body_rates_to_euler_rates``, the
inverse of omega = W(phi, theta) eta'. Both directions are exact to round-off, singular at theta = +-pi/2.
``state`` is the paper's 12-value state after every step, so the limit checks, the odometry and the
metrics are the paper plant's.

Disturbance (the paper's D, evaluated at every stage of RotorPy's integrator, with the stage's time and
attitude; :func:`external_wrench`): a world force m (Dx, Dy, Dz) and a body torque I W(phi, theta)
(Dphi, Dtheta, Dpsi). The force adds exactly (Dx, Dy, Dz) to v'. Since eta'' = W^-1 (omega' - W' eta'),
and the torque adds W D to omega' without changing W' eta', it adds exactly D to the Euler-angle
accelerations, the paper's eqs (4)-(6) entry, at any attitude off theta = +-pi/2.

Integration: RotorPy's ``Multirotor.step`` per tick (``substeps`` steps of dt / substeps), i.e. SciPy's
``solve_ivp`` (``integrator``: RK45, RotorPy's default, RK23 or DOP853; ``rtol``, ``atol``), the command
held over the step, the first trial step the whole step (so no evaluations go into choosing one), the
quaternion renormalised after the step. Deterministic: the same inputs give the same bits in any process.

Failures: RotorPy's ``step`` returns the last accepted state of a failed solve as if it had reached the
end of the step. So any non-finite derivative during a step (a NaN command, a diverged state), or an
error RotorPy raises (a zero-norm quaternion), makes ``state`` all NaN: the limit check then ends the
run with ``non_finite_state``, like the paper plant; ``integration_error`` says what happened.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from quad_common.frames import (
    body_rates_to_euler_rates,
    euler_rates_to_body_rates,
    euler_to_quaternion,
    quaternion_to_euler,
    rotation_matrix,
    world_to_body,
)
from quad_common.mathops import SCALAR
from quad_common.model import QuadrotorParams

INTEGRATORS = ("RK45", "RK23", "DOP853")
ROTOR_DIRECTIONS = (1.0, -1.0, 1.0, -1.0)  # eq 7: rotors 1 and 3 push the body about +z by their drag torque
#: The shortest motor time constant accepted (besides 0): below it RotorPy's explicit solver needs several
#: steps per 2 ms tick (measured: 7 derivative evaluations per tick at 1 ms and above, 18 at 0.5 ms, 61 at
#: 0.1 ms).
MIN_MOTOR_TIME_CONSTANT_S = 1e-3

_NO_DISTURBANCE = (0.0,) * 6


def hover_rotor_speed(params: QuadrotorParams) -> float:
    """The rotor speed [rad/s] at which four rotors carry the vehicle's weight: sqrt(m g / (4 Kp))."""
    return math.sqrt(params.mass * params.gravity / (4.0 * params.thrust_factor))


def rotor_positions(arm_length: float) -> dict[str, np.ndarray]:
    """RotorPy's ``rotor_pos``: the '+' layout of eq 7 (rotors 1, 3 on the body y axis, 2, 4 on x)."""
    l = arm_length  # noqa: E741 (the paper's name)
    return {"r1": np.array([0.0, -l, 0.0]), "r2": np.array([l, 0.0, 0.0]),
            "r3": np.array([0.0, l, 0.0]), "r4": np.array([-l, 0.0, 0.0])}


def vehicle_params(params: QuadrotorParams, motor_time_constant: float) -> dict:
    """RotorPy's ``quad_params`` dictionary of the vehicle ``params`` (see the module docstring)."""
    if params.drag_x != params.drag_y:
        raise ValueError(f"RotorPy's rotor drag k_d acts alike on body x and y: drag_x ({params.drag_x!r}) "
                         f"must equal drag_y ({params.drag_y!r})")
    four_hover = 4.0 * hover_rotor_speed(params)
    return {
        "mass": params.mass,
        "Ixx": params.inertia_x, "Iyy": params.inertia_y, "Izz": params.inertia_z,
        "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "num_rotors": 4,
        "rotor_pos": rotor_positions(params.arm_length),
        "rotor_directions": np.array(ROTOR_DIRECTIONS),
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0,
        "k_eta": params.thrust_factor,
        "k_m": params.drag_torque_factor,
        "k_d": params.drag_x / four_hover,
        "k_z": params.drag_z / four_hover,
        "k_h": 0.0,
        "k_flap": 0.0,
        "tau_m": motor_time_constant if motor_time_constant > 0.0 else math.inf,
        "rotor_speed_min": 0.0,
        "rotor_speed_max": params.rotor_speed_max,
        "motor_noise_std": 0.0,
    }


def to_rotorpy_state(state, rotor_speeds) -> dict[str, np.ndarray]:
    """RotorPy's state dictionary of the paper's 12-value state and four rotor speeds."""
    x, y, z, vx, vy, vz, phi, theta, psi, phi_dot, theta_dot, psi_dot = (float(v) for v in state)
    return {
        "x": np.array([x, y, z]),
        "v": np.array([vx, vy, vz]),
        "q": np.array(euler_to_quaternion(phi, theta, psi)),
        "w": np.array(euler_rates_to_body_rates(phi, theta, phi_dot, theta_dot, psi_dot)),
        "wind": np.zeros(3),
        "rotor_speeds": np.array([float(w) for w in rotor_speeds]),
    }


def from_rotorpy_state(rp: dict) -> list[float]:
    """The paper's 12-value state (world position and velocity, ZYX Euler angles and their rates)."""
    q = [float(v) for v in rp["q"]]
    phi, theta, psi = quaternion_to_euler(*q)
    p, q_rate, r = (float(v) for v in rp["w"])
    return [*(float(v) for v in rp["x"]), *(float(v) for v in rp["v"]), phi, theta, psi,
            *body_rates_to_euler_rates(phi, theta, p, q_rate, r)]


def rotor_relative_speed(rotor_speeds) -> float:
    """Omega_r = -w1 + w2 - w3 + w4: the rotors' net spin about body +z (quad_common.model's convention)."""
    return sum(-d * float(w) for d, w in zip(ROTOR_DIRECTIONS, rotor_speeds))


def external_wrench(mass: float, inertia, rotor_inertia: float, quaternion, body_rates, rotor_speeds,
                    disturbance):
    """What this adapter adds to RotorPy's wrench: (world force [N], body torque [N m]).

    Force m (Dx, Dy, Dz); torque I W(phi, theta) (Dphi, Dtheta, Dpsi), which adds exactly D to the
    Euler-angle accelerations, plus the gyroscopic moment -omega x (Jr Omega_r e3) of the rotors.
    ``quaternion`` need not be of unit norm (an integrator stage's is not quite)."""
    dx, dy, dz, dphi, dtheta, dpsi = disturbance
    qx, qy, qz, qw = (float(v) for v in quaternion)
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    phi, theta, _ = quaternion_to_euler(qx / norm, qy / norm, qz / norm, qw / norm)
    wx, wy, wz = euler_rates_to_body_rates(phi, theta, dphi, dtheta, dpsi)  # W D
    p, q, _ = (float(v) for v in body_rates)
    spin = rotor_inertia * rotor_relative_speed(rotor_speeds)  # Jr Omega_r, along body z
    ix, iy, iz = inertia
    force = np.array([mass * dx, mass * dy, mass * dz])
    torque = np.array([ix * wx - q * spin, iy * wy + p * spin, iz * wz])
    return force, torque


@functools.cache
def _vehicle_class():
    """RotorPy's Multirotor with the external wrench added to its dynamics. Built on first use, so that
    RotorPy (and scipy.integrate, about 1 s of imports) load only in a run that flies it."""
    from rotorpy.vehicles.multirotor import Multirotor

    class PaperVehicle(Multirotor):
        def __init__(self, quad_params, gravity, rotor_inertia, disturbance_at, **kwargs):
            super().__init__(quad_params, **kwargs)
            self.g = gravity
            self.weight = np.array([0.0, 0.0, -self.mass * gravity])
            self.rotor_inertia = rotor_inertia
            self.disturbance_at = disturbance_at
            self.diagonal_inertia = (self.Ixx, self.Iyy, self.Izz)
            self.step_start = 0.0  # the time of the step's start: RotorPy's ODE time runs from 0
            self.non_finite = False

        def _s_dot_fn(self, t, s, cmd_rotor_speeds):
            return self.derivative(s, cmd_rotor_speeds, self.disturbance_at(self.step_start + t))

        def derivative(self, s, cmd_rotor_speeds, disturbance):
            """RotorPy's d(state)/dt plus the external wrench (its model is autonomous: t is unused)."""
            s_dot = super()._s_dot_fn(0.0, s, cmd_rotor_speeds)
            force, torque = external_wrench(self.mass, self.diagonal_inertia, self.rotor_inertia, s[6:10],
                                            s[10:13], s[16:20], disturbance)
            s_dot[3:6] += force / self.mass
            s_dot[10:13] += self.inv_inertia @ torque
            if not np.all(np.isfinite(s_dot)):
                self.non_finite = True
            return s_dot

    return PaperVehicle


class RotorPyPlant:
    """The true vehicle flown by RotorPy's Multirotor, stepped one control tick at a time.

    The interface of quad_plant.dynamics.QuadrotorPlant on the scalar backend (one vehicle; RotorPy's
    batched vehicle is PyTorch's, see docs/plant-models.md). After :meth:`step`: ``state`` (the paper's 12
    values at t + dt), ``time``, ``commanded_inputs``, ``rotor_speeds`` (RotorPy's, at t + dt),
    ``rotor_speeds_sq``, ``applied_inputs`` and ``omega_r`` (what those speeds give through RotorPy's
    allocation), ``saturated_rotors`` (the commanded speed of rotor i was outside [0, rotor_speed_max]),
    ``saturated`` and ``disturbance_value`` (D at t). ``rotorpy_state`` is RotorPy's own state dictionary.
    ``params.rotor_speed_max`` is the rotor limit (model.rotor_speed_max, the one the allocation uses).
    """

    def __init__(self, params: QuadrotorParams, disturbance=None, motor_time_constant: float = 0.005,
                 aero: bool = True, integrator: str = "RK45",
                 rtol: float = 1e-3, atol: float = 1e-6, substeps: int = 1, state0=None):
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        rotor_speed_max = params.rotor_speed_max
        if not (math.isfinite(rotor_speed_max) and rotor_speed_max > 0.0):
            raise ValueError(f"rotor_speed_max must be > 0, got {rotor_speed_max!r}")
        if not (motor_time_constant == 0.0 or MIN_MOTOR_TIME_CONSTANT_S <= motor_time_constant < math.inf):
            raise ValueError(f"motor_time_constant must be 0 (instantaneous) or at least "
                             f"{MIN_MOTOR_TIME_CONSTANT_S} s, got {motor_time_constant!r}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        if not (0.0 < rtol < 1.0 and 0.0 < atol < math.inf):
            raise ValueError(f"rtol must be in (0, 1) and atol > 0, got {rtol!r}, {atol!r}")
        self.params = params
        self.disturbance = disturbance
        self.ops = SCALAR
        self.rotor_speed_max = float(rotor_speed_max)
        self.motor_time_constant = float(motor_time_constant)
        self.substeps = int(substeps)
        self.hover_rotor_speed = hover_rotor_speed(params)
        self._evaluate = disturbance.evaluate if disturbance is not None and getattr(
            disturbance, "active", True) else (lambda t: _NO_DISTURBANCE)
        self.vehicle = _vehicle_class()(
            vehicle_params(params, self.motor_time_constant),
            params.gravity, params.rotor_inertia, self._evaluate, control_abstraction="cmd_ctbm",
            aero=bool(aero), integrator_kwargs={"method": integrator, "rtol": rtol, "atol": atol})
        self.reset([0.0] * 12 if state0 is None else state0)

    def reset(self, state0, t0: float = 0.0):
        """Set the state (the paper's 12 values) and forget the last tick; lagging rotors spin at hover
        speed, instantaneous ones stand (nothing commanded yet), as in the paper plant."""
        state0 = list(state0)
        if len(state0) != 12:
            raise ValueError(f"state must have 12 values, got {len(state0)}")
        start = self.hover_rotor_speed if self.motor_time_constant > 0.0 else 0.0
        self.rotorpy_state = to_rotorpy_state(state0, (start,) * 4)
        self.state = from_rotorpy_state(self.rotorpy_state)
        self.time = t0
        self.integration_error = None
        self.vehicle.non_finite = False
        self.commanded_inputs = (0.0, 0.0, 0.0, 0.0)
        self._cmd_rotor_speeds = np.full(4, start)
        self._set_rotor_speeds(self.rotorpy_state["rotor_speeds"])
        self.saturated_rotors = (False,) * 4
        self.saturated = False
        self.disturbance_value = self._evaluate(t0)

    def _set_rotor_speeds(self, speeds):
        """The rotor speeds now and what they apply through RotorPy's allocation: u1, l u2, l u3, u4."""
        self.rotor_speeds = tuple(float(w) for w in speeds)
        self.rotor_speeds_sq = tuple(w * w for w in self.rotor_speeds)
        thrust, mx, my, mz = self.vehicle.f_to_TM @ (self.vehicle.k_eta * np.array(self.rotor_speeds_sq))
        l = self.params.arm_length  # noqa: E741
        self.applied_inputs = (float(thrust), float(mx) / l, float(my) / l, float(mz))
        self.omega_r = rotor_relative_speed(self.rotor_speeds)

    def step(self, t: float, dt: float, u1, u2, u3, u4):
        """Integrate [t, t + dt] with the command held; returns the new state (the paper's 12 values).

        The returned list is the plant's own ``state``: read it, do not modify it in place."""
        vehicle, wmax, n = self.vehicle, self.rotor_speed_max, self.substeps
        l = self.params.arm_length  # noqa: E741
        control = {"cmd_thrust": u1, "cmd_moment": np.array([l * u2, l * u3, u4])}
        self.commanded_inputs = (u1, u2, u3, u4)
        self.disturbance_value = self._evaluate(t)
        h = dt / n
        vehicle.integrator_kwargs["first_step"] = h
        rp = self.rotorpy_state
        vehicle.non_finite = False
        with np.errstate(all="ignore"):
            raw = vehicle.get_cmd_motor_speeds(rp, control)  # RotorPy's allocation: signed speeds
            self.saturated_rotors = tuple(not (0.0 <= float(w) <= wmax) for w in raw)  # also for NaN
            self.saturated = any(self.saturated_rotors)
            self._cmd_rotor_speeds = np.clip(raw, 0.0, wmax)
            try:
                for k in range(n):
                    if self.motor_time_constant == 0.0:
                        rp = {**rp, "rotor_speeds": self._cmd_rotor_speeds.copy()}
                    vehicle.step_start = t + k * h
                    rp = vehicle.step(rp, control, h)
            except (ValueError, ArithmeticError) as err:  # e.g. a zero-norm (NaN) quaternion
                vehicle.non_finite = True
                self.integration_error = f"RotorPy: {err}"
        self.time = t + dt
        if vehicle.non_finite or not all(np.all(np.isfinite(v)) for v in rp.values()):
            self.integration_error = self.integration_error or f"non-finite derivative in [{t}, {t + dt}]"
            self.state = [math.nan] * 12
            return self.state
        self.rotorpy_state = rp
        self._set_rotor_speeds(rp["rotor_speeds"])
        self.state = from_rotorpy_state(rp)
        return self.state

    def specific_force(self, disturbance):
        """What an accelerometer at the centre of mass reads now [m/s^2, body frame]: RotorPy's body force
        (thrust and rotor drag from the current rotor speeds) plus the disturbance force, over m."""
        rp, m = self.rotorpy_state, self.params.mass
        rot = rotation_matrix(*self.state[6:9])
        airspeed = np.array(world_to_body(rot, *(float(v) for v in rp["v"])))
        force, _ = self.vehicle.compute_body_wrench(rp["w"], rp["rotor_speeds"], airspeed)
        dx, dy, dz = world_to_body(rot, *disturbance[:3])
        return (float(force[0]) / m + dx, float(force[1]) / m + dy, float(force[2]) / m + dz)
