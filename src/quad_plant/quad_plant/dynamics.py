"""The simulated quadrotor: eqs (1)-(8) integrated with fixed-step RK4, rotor saturation, limit checks.

State (the paper's states, a list of 12 values, floats for one run or arrays of shape (B,) for a batch):

    [x, y, z, vx, vy, vz, phi, theta, psi, phi_dot, theta_dot, psi_dot]

world ENU position [m] and velocity [m/s]; ZYX Euler angles roll phi, pitch theta, yaw psi [rad] and
their time derivatives [rad/s] (Euler-angle rates, not body rates).

Equations (corrected as in quad_common.model; see its docstring):

    x'' = b1 x' + Vx + Dx,   y'' = b2 y' + Vy + Dy,   z'' = b3 z' + Vz + Dz               (1)-(3)
    Vx = (c phi s theta c psi + s phi s psi) u1/m
    Vy = (c phi s theta s psi - s phi c psi) u1/m      (the paper prints "+")               (8)
    Vz = -g + c phi c theta u1/m
    phi''   = f_phi(Omega)   + a1 u2 + Dphi                                                 (4)
    theta'' = f_theta(Omega) + a2 u3 + Dtheta                                               (5)
    psi''   = f_psi(Omega)   + a3 u4 + Dpsi        (the paper prints a3 u2)                 (6)

with f(Omega) = quad_common.model.rotational_drift (eq 38) and the gyroscopic terms set by
Omega_r = -w1 + w2 - w3 + w4 (the net rotor spin about +z) of the applied rotor speeds.

Actuators: each tick the commanded (u1, u2, u3, u4) goes through the mixer inverse (eq 7, corrected) to
squared rotor speeds, each w_i^2 is clipped to [0, rotor_speed_max^2], and the clipped speeds are mixed
back to the applied inputs. Inputs and Omega_r are held over the tick (zero-order hold); the disturbance
is a smooth function of time and is evaluated at every RK4 stage time.

Motor lag (``time_constant`` tau > 0; not in the paper, whose rotors are instantaneous): each rotor's
speed follows its clipped commanded speed c_i through w_i' = (c_i - w_i) / tau. With c_i held over the
tick the solution is exact, w_i(t_k + s) = c_i + (w_i(t_k) - c_i) exp(-s / tau), and it is evaluated at
every RK4 stage time, so the inputs and Omega_r vary within the tick as the rotor speeds do. The rotors
start at the true vehicle's hover speed sqrt(m g / (4 Kp)). With tau = 0 the code path (and every bit
of its result) is the instantaneous one above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from quad_common.frames import rotation_matrix, world_to_body
from quad_common.mathops import SCALAR, stack_rows
from quad_common.model import (
    ModelCoefficients,
    QuadrotorParams,
    coefficients,
    mix,
    rotational_drift,
    rotor_inputs,
    rotor_relative_speed,
    rotor_speeds_squared,
)

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
STATE_SIZE = len(STATE_NAMES)
X, Y, Z, VX, VY, VZ, PHI, THETA, PSI, PHI_DOT, THETA_DOT, PSI_DOT = range(STATE_SIZE)
POSITION = slice(X, Z + 1)
VELOCITY = slice(VX, VZ + 1)
ANGLES = slice(PHI, PSI + 1)
RATES = slice(PHI_DOT, PSI_DOT + 1)

_NO_DISTURBANCE = (0.0,) * 6


def _accelerations(c, gravity, state, thrust_acc, in_phi, in_theta, in_psi, dist, omega_r, ops):
    """d(state)/dt with the inputs already scaled: thrust_acc = u1/m, in_phi = a1 u2, in_theta = a2 u3,
    in_psi = a3 u4 (all held over a tick, so the plant scales them once per tick)."""
    _, _, _, vx, vy, vz, phi, theta, psi, phi_dot, theta_dot, psi_dot = state
    cphi, sphi = ops.cos(phi), ops.sin(phi)
    cth, sth = ops.cos(theta), ops.sin(theta)
    cpsi, spsi = ops.cos(psi), ops.sin(psi)
    dx, dy, dz, dphi, dtheta, dpsi = dist
    f_phi, f_theta, f_psi = rotational_drift(c, phi_dot, theta_dot, psi_dot, omega_r)
    cphi_sth = cphi * sth
    return [
        vx,
        vy,
        vz,
        c.b1 * vx + (cphi_sth * cpsi + sphi * spsi) * thrust_acc + dx,
        c.b2 * vy + (cphi_sth * spsi - sphi * cpsi) * thrust_acc + dy,
        c.b3 * vz + (cphi * cth * thrust_acc - gravity) + dz,
        phi_dot,
        theta_dot,
        psi_dot,
        f_phi + in_phi + dphi,
        f_theta + in_theta + dtheta,
        f_psi + in_psi + dpsi,
    ]


def derivatives(coeffs: ModelCoefficients, mass, gravity, state, inputs, disturbance, omega_r, ops=SCALAR):
    """d(state)/dt of eqs (1)-(6) and (8).

    ``coeffs`` = quad_common.model.coefficients(params); ``mass`` m [kg], ``gravity`` g [m/s^2];
    ``state`` the 12 values of :data:`STATE_NAMES`; ``inputs`` = (u1, u2, u3, u4) [N, N, N, N m]
    (roll torque l u2, pitch torque l u3, yaw torque u4); ``disturbance`` = (Dx, Dy, Dz, Dphi, Dtheta,
    Dpsi); ``omega_r`` = -w1 + w2 - w3 + w4 [rad/s]. Returns a list of 12 derivatives."""
    u1, u2, u3, u4 = inputs
    return _accelerations(coeffs, gravity, state, u1 / mass, coeffs.a1 * u2, coeffs.a2 * u3, coeffs.a3 * u4,
                          disturbance, omega_r, ops)


class QuadrotorPlant:
    """The true vehicle: eqs (1)-(8) with rotor saturation, stepped one control tick at a time.

    ``params`` are the TRUE physical parameters (fields may be floats, or arrays of shape (B,) for a
    batch with ``ops=ARRAY``); the controllers keep their own (nominal) model. ``disturbance`` is any
    object with ``evaluate(t) -> (Dx, Dy, Dz, Dphi, Dtheta, Dpsi)`` (None: no disturbance).
    ``rotor_speed_max`` overrides ``params.rotor_speed_max``; ``time_constant`` is the rotor lag tau [s]
    (0: instantaneous rotors).

    After :meth:`step`, these describe the tick just integrated:
    ``state`` (at t + dt), ``time``, ``commanded_inputs``, ``rotor_speeds`` (w1..w4 [rad/s] at t + dt:
    the speeds held over the tick without lag) and ``rotor_speeds_sq``, ``applied_inputs`` and
    ``omega_r`` (the inputs and Omega_r those speeds give), ``saturated_rotors`` (four flags: the
    commanded w_i^2 was clipped), ``saturated`` (any rotor clipped) and ``disturbance_value`` (D at the
    step's start time t). Flags are bools for floats and boolean arrays for a batch.
    """

    def __init__(self, params: QuadrotorParams, disturbance=None, ops=SCALAR, rotor_speed_max=None,
                 substeps: int = 1, state0=None, time_constant: float = 0.0):
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        rotor_speed_max = params.rotor_speed_max if rotor_speed_max is None else rotor_speed_max
        if np.any(np.asarray(rotor_speed_max) <= 0.0):
            raise ValueError(f"rotor_speed_max must be > 0, got {rotor_speed_max!r}")
        if not (math.isfinite(time_constant) and time_constant >= 0.0):
            raise ValueError(f"time_constant must be a finite number >= 0 [s], got {time_constant!r}")
        self.params = params
        self.coeffs = coefficients(params)
        self.disturbance = disturbance
        self.ops = ops
        self.rotor_speed_max = rotor_speed_max
        self.time_constant = float(time_constant)
        self.substeps = int(substeps)
        self._scalar = ops.name == "scalar"
        self._mass = params.mass
        self._gravity = params.gravity
        self._w_sq_max = rotor_speed_max * rotor_speed_max
        self._evaluate = disturbance.evaluate if disturbance is not None and getattr(
            disturbance, "active", True) else (lambda t: _NO_DISTURBANCE)
        # The batch shape the parameters imply (() for one run), so a batch state is always (B,) arrays.
        if self._scalar:
            self._shape = ()
        else:
            shapes = [np.shape(getattr(params, f.name)) for f in fields(params) if f.name != "drag_form"]
            shapes.append(np.shape(rotor_speed_max))
            if disturbance is not None and getattr(disturbance, "batch_size", None) is not None:
                shapes.append((disturbance.batch_size,))
            self._shape = np.broadcast_shapes(*shapes)
        self.reset([0.0] * STATE_SIZE if state0 is None else state0)

    def reset(self, state0, t0: float = 0.0):
        """Set the state (12 values: floats, or arrays for a batch) and forget the last tick."""
        state0 = list(state0)
        if len(state0) != STATE_SIZE:
            raise ValueError(f"state must have {STATE_SIZE} values {STATE_NAMES}, got {len(state0)}")
        if self._scalar:
            self.state = [float(v) for v in state0]
        else:
            shape = np.broadcast_shapes(self._shape, *(np.shape(v) for v in state0))
            self.state = [np.array(np.broadcast_to(np.asarray(v, dtype=float), shape)) for v in state0]
        self.time = t0
        zero = 0.0 if self._scalar else np.zeros(np.shape(self.state[0]))
        no = False if self._scalar else np.zeros(np.shape(self.state[0]), dtype=bool)
        self.commanded_inputs = (zero, zero, zero, zero)
        self.applied_inputs = (zero, zero, zero, zero)
        self.rotor_speeds_sq = (zero, zero, zero, zero)
        self.rotor_speeds = (zero, zero, zero, zero)
        self.omega_r = zero
        if self.time_constant > 0.0:  # lagging rotors start spinning at the true vehicle's hover speed
            hover_sq = zero + self._mass * self._gravity / (4.0 * self.params.thrust_factor)
            self._set_rotor_speeds((self.ops.sqrt(hover_sq),) * 4)
        self.saturated_rotors = (no, no, no, no)
        self.saturated = no
        self.disturbance_value = self._evaluate(t0)

    def _set_rotor_speeds(self, speeds):
        """The rotor speeds now, and what they apply: w_i^2, the inputs (eq 7) and Omega_r."""
        self.rotor_speeds = tuple(speeds)
        self.rotor_speeds_sq = tuple(w * w for w in speeds)
        self.applied_inputs, self.omega_r = rotor_inputs(self.params, self.ops, *speeds)

    def _clipped(self, u1, u2, u3, u4):
        """The commanded w_i^2 clipped to [0, rotor_speed_max^2]; records the command and the flags."""
        raw = rotor_speeds_squared(self.params, u1, u2, u3, u4)
        w_sq = tuple(self.ops.clip(v, 0.0, self._w_sq_max) for v in raw)
        flags = tuple(c != r for c, r in zip(w_sq, raw))  # also True for a NaN command
        self.commanded_inputs = (u1, u2, u3, u4)
        self.saturated_rotors = flags
        self.saturated = flags[0] | flags[1] | flags[2] | flags[3]
        return w_sq

    def apply_actuators(self, u1, u2, u3, u4):
        """Saturate a command through instantaneous rotors; sets and returns the applied (u1, u2, u3, u4)."""
        ops = self.ops
        w_sq = self._clipped(u1, u2, u3, u4)
        self.rotor_speeds_sq = w_sq
        self.rotor_speeds = tuple(ops.sqrt(v) for v in w_sq)
        self.omega_r = rotor_relative_speed(ops, *w_sq)
        self.applied_inputs = mix(self.params, *w_sq)
        return self.applied_inputs

    def step(self, t: float, dt: float, u1, u2, u3, u4):
        """Integrate [t, t + dt] with ``substeps`` RK4 steps, the command held. Returns the new state.

        The returned list is the plant's own ``state``: read it, do not modify it in place."""
        if self.time_constant > 0.0:
            return self._step_lagging(t, dt, u1, u2, u3, u4)
        c = self.coeffs
        v1, v2, v3, v4 = self.apply_actuators(u1, u2, u3, u4)
        thrust_acc = v1 / self._mass
        in_phi, in_theta, in_psi = c.a1 * v2, c.a2 * v3, c.a3 * v4
        omega_r, gravity, ops, evaluate = self.omega_r, self._gravity, self.ops, self._evaluate

        n = self.substeps
        h = dt / n
        hh = 0.5 * h
        h6 = h / 6.0
        s = self.state
        d0 = evaluate(t)
        self.disturbance_value = d0
        for k in range(n):
            t0 = t + k * h
            d_mid = evaluate(t0 + hh)
            d_end = evaluate(t + (k + 1) * h)
            k1 = _accelerations(c, gravity, s, thrust_acc, in_phi, in_theta, in_psi, d0, omega_r, ops)
            k2 = _accelerations(c, gravity, [a + hh * b for a, b in zip(s, k1)],
                                thrust_acc, in_phi, in_theta, in_psi, d_mid, omega_r, ops)
            k3 = _accelerations(c, gravity, [a + hh * b for a, b in zip(s, k2)],
                                thrust_acc, in_phi, in_theta, in_psi, d_mid, omega_r, ops)
            k4 = _accelerations(c, gravity, [a + h * b for a, b in zip(s, k3)],
                                thrust_acc, in_phi, in_theta, in_psi, d_end, omega_r, ops)
            s = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
            d0 = d_end
        self.state = s
        self.time = t + dt
        return s

    def _step_lagging(self, t: float, dt: float, u1, u2, u3, u4):
        """:meth:`step` with first-order rotors: the inputs at each RK4 stage come from the exact rotor
        speeds at that stage's time (see the module docstring)."""
        c, ops, evaluate, gravity, mass = self.coeffs, self.ops, self._evaluate, self._gravity, self._mass
        target = tuple(ops.sqrt(v) for v in self._clipped(u1, u2, u3, u4))
        start = self.rotor_speeds
        tau, n = self.time_constant, self.substeps
        h = dt / n
        hh = 0.5 * h
        h6 = h / 6.0

        def drive(elapsed):
            """(u1/m, a1 u2, a2 u3, a3 u4, Omega_r) from the rotor speeds ``elapsed`` s into the tick."""
            decay = math.exp(-elapsed / tau)
            (v1, v2, v3, v4), omega_r = rotor_inputs(self.params, ops, *(w_c + (w_0 - w_c) * decay
                                                                       for w_c, w_0 in zip(target, start)))
            return v1 / mass, c.a1 * v2, c.a2 * v3, c.a3 * v4, omega_r

        s = self.state
        d0 = evaluate(t)
        self.disturbance_value = d0
        drive0 = drive(0.0)
        for k in range(n):
            t0 = t + k * h
            d_mid, d_end = evaluate(t0 + hh), evaluate(t + (k + 1) * h)
            drive_mid, drive_end = drive(k * h + hh), drive((k + 1) * h)
            k1 = _accelerations(c, gravity, s, *drive0[:4], d0, drive0[4], ops)
            k2 = _accelerations(c, gravity, [a + hh * b for a, b in zip(s, k1)], *drive_mid[:4], d_mid,
                                drive_mid[4], ops)
            k3 = _accelerations(c, gravity, [a + hh * b for a, b in zip(s, k2)], *drive_mid[:4], d_mid,
                                drive_mid[4], ops)
            k4 = _accelerations(c, gravity, [a + h * b for a, b in zip(s, k3)], *drive_end[:4], d_end,
                                drive_end[4], ops)
            s = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
            d0, drive0 = d_end, drive_end
        decay = math.exp(-dt / tau)
        self._set_rotor_speeds(tuple(w_c + (w_0 - w_c) * decay for w_c, w_0 in zip(target, start)))
        self.state = s
        self.time = t + dt
        return s

    def specific_force(self, disturbance):
        """What an accelerometer at the centre of mass reads now [m/s^2, body frame]: R^T (a + g e3) with the
        inputs the rotors apply now (``applied_inputs``: the ones held over the last tick, or with motor lag
        the lagging speeds' at this instant) and ``disturbance`` (D counts as a force). Scalar backend."""
        p = self.params
        d = derivatives(self.coeffs, p.mass, p.gravity, self.state, self.applied_inputs, disturbance, self.omega_r)
        return world_to_body(rotation_matrix(*self.state[ANGLES]), d[3], d[4], d[5] + p.gravity)


# Limits ----------------------------------------------------------------------------------------------

LIMIT_STATUSES = ("non_finite_state", "tilt_limit", "position_limit", "rate_limit", "speed_limit")
"""The causes :func:`check_limits` reports, in priority order. A batch gets codes: 0 = within limits,
i + 1 = LIMIT_STATUSES[i]."""
STATUS_OK = 0
STATUS_CODES = {name: i + 1 for i, name in enumerate(LIMIT_STATUSES)}


def status_name(code: int) -> str | None:
    """The status string of a batch code (None for 0)."""
    return None if int(code) == STATUS_OK else LIMIT_STATUSES[int(code) - 1]


@dataclass(frozen=True)
class PlantLimits:
    """Bounds past which a run is declared failed (a diverged run is stopped, not integrated to inf).

    tilt = acos(cos phi cos theta), the angle between the body z axis and the world z axis."""

    max_tilt_rad: float = 1.4
    max_abs_position_m: float = 50.0  # on each of |x|, |y|, |z|
    max_rate_rad_s: float = 50.0  # on each of |phi_dot|, |theta_dot|, |psi_dot|
    max_speed_m_s: float = 50.0  # on sqrt(vx^2 + vy^2 + vz^2)

    def __post_init__(self):
        if not 0.0 < self.max_tilt_rad <= math.pi:
            raise ValueError(f"max_tilt_rad must be in (0, pi], got {self.max_tilt_rad!r}")
        for name in ("max_abs_position_m", "max_rate_rad_s", "max_speed_m_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        # tilt > max  <=>  cos(phi) cos(theta) < cos(max) on [0, pi]: no acos, no domain error.
        object.__setattr__(self, "_cos_tilt", math.cos(self.max_tilt_rad))
        object.__setattr__(self, "_speed_sq", self.max_speed_m_s ** 2)


def check_limits(state, limits: PlantLimits, ops=SCALAR):
    """Which limit the state breaks, if any.

    Scalar backend: None, or the first broken cause of :data:`LIMIT_STATUSES` (in that priority order).
    Array backend: an int8 array of codes, one per batch member (0 = ok, i + 1 = LIMIT_STATUSES[i]),
    so a batch simulator can do ``failed = codes != 0`` and ``status_name(codes[m])``."""
    x, y, z, vx, vy, vz, phi, theta, _, phi_dot, theta_dot, psi_dot = state
    pos, rate = limits.max_abs_position_m, limits.max_rate_rad_s
    if ops.name == "scalar":
        isfinite = math.isfinite
        for v in state:
            if not isfinite(v):
                return "non_finite_state"
        if math.cos(phi) * math.cos(theta) < limits._cos_tilt:
            return "tilt_limit"
        if abs(x) > pos or abs(y) > pos or abs(z) > pos:
            return "position_limit"
        if abs(phi_dot) > rate or abs(theta_dot) > rate or abs(psi_dot) > rate:
            return "rate_limit"
        if vx * vx + vy * vy + vz * vz > limits._speed_sq:
            return "speed_limit"
        return None
    with np.errstate(invalid="ignore", over="ignore"):
        s = stack_rows(state)
        a = np.abs(s)
        causes = stack_rows((
            ~np.isfinite(s).all(axis=0),
            np.cos(phi) * np.cos(theta) < limits._cos_tilt,
            a[POSITION].max(axis=0) > pos,
            a[RATES].max(axis=0) > rate,
            vx * vx + vy * vy + vz * vz > limits._speed_sq,
        ))
    # The first broken cause in priority order (argmax finds the first True), 0 where none is.
    return np.where(causes.any(axis=0), causes.argmax(axis=0) + 1, 0).astype(np.int8)
