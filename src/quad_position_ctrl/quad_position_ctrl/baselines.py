"""Baseline horizontal position laws the paper compares against, in their standard forms (implementation
notes, section 7; docs/tuning.md for the gains). The same forms as the altitude baselines
(quad_altitude_ctrl.baselines), per horizontal axis chi in {x, y} with the nominal model's drag b1, b2:
chi'' = b chi' + V + D (eqs 1-2). Every gain is a pair (x, y).

Interface (as RBFNNBC): ``reset()``, ``update(x, x_dot, y, y_dot, x_d, x_d_dot, x_d_ddot, y_d, y_d_dot,
y_d_ddot, dt) -> (Vx, Vy)`` and, for a bumpless runtime switch, ``align((Vx_prev, Vy_prev), x, x_dot, y,
y_dot, x_d, x_d_dot, x_d_ddot, y_d, y_d_dot, y_d_ddot)``: called with the arguments the first ``update``
after the switch will get, it seeds each axis's integrator or adaptive state so that this first output
equals the previous one (or comes as close as the state allows). States advance after use.

* :class:`PositionAB`, adaptive backstepping after [40] (Labbadi and Cherkaoui 2019)::

      e1 = chi - chi_d,  alpha1 = chi_d' - c1 e1,  e2 = chi' - alpha1
      V  = chi_d'' - c1 (e2 - c1 e1) - b chi' - e1 - c2hat e2,   c2hat' = gamma e2^2, c2hat in [c2(0), c2_max]

  align: c2hat = (rest - V_prev) / e2, clipped to [c2_initial, c2_max]; unchanged where e2 = 0.
* :class:`PositionISMC`, integral sliding mode after [45]::

      s = e' + k1 e + k2 int(e),   V = chi_d'' - b chi' - k1 e' - k2 e - k3 s - k4 sat(s / phi)

  align: int(e) solved exactly (the output is strictly monotone in it).
* :class:`PositionPID`, cascaded PID (PX4 style)::

      v_sp = chi_d' - kp_pos e,  ev = v_sp - chi',  V = chi_d'' + kp_vel ev + I - kd_vel dchi'/dt,
      I' = ki_vel ev clamped to |I| <= integral_limit

  model-free (no drag term); D on the measured velocity by backward difference (0 on the first sample).
  align: I = V_prev - (the other terms), clamped; the derivative restarts.
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.mathops import SCALAR

_ALIGN_TINY = 1e-9


def _pair(name, value):
    if len(value) != 2:
        raise ValueError(f"{name} needs 2 values (x, y), got {value!r}")
    return tuple(value)


class _TwoAxisLaw:
    """(Vx, Vy) from two independent axis laws (``_make_axes`` builds them)."""

    def _make_axes(self):
        raise NotImplementedError

    def reset(self) -> None:
        self.axes = self._make_axes()

    def update(self, x, x_dot, y, y_dot, x_d, x_d_dot, x_d_ddot, y_d, y_d_dot, y_d_ddot, dt):
        return (self.axes[0].update(x, x_dot, x_d, x_d_dot, x_d_ddot, dt),
                self.axes[1].update(y, y_dot, y_d, y_d_dot, y_d_ddot, dt))

    def align(self, previous_output, x, x_dot, y, y_dot, x_d, x_d_dot, x_d_ddot, y_d, y_d_dot, y_d_ddot) -> None:
        self.axes[0].align(previous_output[0], x, x_dot, x_d, x_d_dot, x_d_ddot)
        self.axes[1].align(previous_output[1], y, y_dot, y_d, y_d_dot, y_d_ddot)


# --- Adaptive backstepping [40] ----------------------------------------------------------------------


@dataclass(frozen=True)
class PositionABGains:
    c1: tuple[float, float] = (3.227, 3.227)  # notes sec. 7 (public re-implementation of [40])
    adaptation_rate: tuple[float, float] = (0.1, 0.1)  # gamma, notes sec. 7
    c2_initial: tuple[float, float] = (10.0, 10.0)  # c2hat(0): not in [40] (0 is badly detuned, notes sec. 9)
    c2_max: tuple[float, float] = (50.0, 50.0)  # bound on c2hat: not in [40]

    def __post_init__(self):
        for name in ("c1", "adaptation_rate", "c2_initial", "c2_max"):
            _pair(name, getattr(self, name))
        if min(self.c1) <= 0.0 or min(self.adaptation_rate) < 0.0 or min(self.c2_initial) < 0.0:
            raise ValueError("AB needs c1 > 0, adaptation_rate >= 0 and c2_initial >= 0")
        if any(a > b for a, b in zip(self.c2_initial, self.c2_max)):
            raise ValueError(f"AB needs c2_initial <= c2_max, got {self.c2_initial} > {self.c2_max}")


class _ABAxis:
    def __init__(self, c1, rate, c2_initial, c2_max, b, ops):
        self.c1, self.rate, self.c2_initial, self.c2_max, self.b, self.ops = c1, rate, c2_initial, c2_max, b, ops
        self.c2_hat = c2_initial

    def _terms(self, chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot):
        c1 = self.c1
        e1 = chi - chi_d
        e2 = chi_dot - (chi_d_dot - c1 * e1)
        return e2, chi_d_ddot - c1 * (e2 - c1 * e1) - self.b * chi_dot - e1

    def update(self, chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot, dt):
        e2, rest = self._terms(chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot)
        v = rest - self.c2_hat * e2
        self.c2_hat = self.ops.minimum(self.c2_hat + dt * self.rate * e2 * e2, self.c2_max)
        return v

    def align(self, previous, chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot):
        ops = self.ops
        e2, rest = self._terms(chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot)
        active = abs(e2) > _ALIGN_TINY
        seeded = ops.clip((rest - previous) / ops.where(active, e2, 1.0), self.c2_initial, self.c2_max)
        self.c2_hat = ops.where(active, seeded, self.c2_hat)


class PositionAB(_TwoAxisLaw):
    """Adaptive backstepping after [40], per horizontal axis."""

    def __init__(self, gains: PositionABGains, drag_coefficients: tuple[float, float], ops=SCALAR):
        self.gains, self.drag, self.ops = gains, tuple(drag_coefficients), ops
        self.reset()

    def _make_axes(self):
        g = self.gains
        return tuple(_ABAxis(g.c1[i], g.adaptation_rate[i], g.c2_initial[i], g.c2_max[i], self.drag[i], self.ops)
                     for i in range(2))


# --- Integral sliding mode [45] ----------------------------------------------------------------------


@dataclass(frozen=True)
class PositionISMCGains:
    k1: tuple[float, float] = (4.0, 4.0)  # notes sec. 7 starting gains
    k2: tuple[float, float] = (4.0, 4.0)
    k3: tuple[float, float] = (8.0, 8.0)
    k4: tuple[float, float] = (2.5, 2.5)
    boundary_layer: float = 0.05  # phi of sat(s/phi); notes 0.02-0.05

    def __post_init__(self):
        for name in ("k1", "k2", "k3", "k4"):
            _pair(name, getattr(self, name))
        if min(self.k1 + self.k2 + self.k3) <= 0.0 or min(self.k4) < 0.0 or self.boundary_layer <= 0.0:
            raise ValueError("ISMC needs k1, k2, k3, boundary_layer > 0 and k4 >= 0")


class _ISMCAxis:
    def __init__(self, k1, k2, k3, k4, phi, b, ops):
        self.k1, self.k2, self.k3, self.k4, self.phi, self.b, self.ops = k1, k2, k3, k4, phi, b, ops
        self.integral = 0.0
        self.surface = 0.0

    def _terms(self, chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot):
        e, e_dot = chi - chi_d, chi_dot - chi_d_dot
        return e, e_dot, chi_d_ddot - self.b * chi_dot - self.k1 * e_dot - self.k2 * e

    def update(self, chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot, dt):
        e, e_dot, rest = self._terms(chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot)
        s = e_dot + self.k1 * e + self.k2 * self.integral
        v = rest - self.k3 * s - self.k4 * self.ops.sat(s / self.phi)
        self.integral = self.integral + dt * e
        self.surface = s
        return v

    def align(self, previous, chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot):
        ops = self.ops
        e, e_dot, rest = self._terms(chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot)
        required = rest - previous  # = k3 s + k4 sat(s/phi), strictly increasing in s
        edge = self.k3 * self.phi + self.k4
        s = ops.where(abs(required) <= edge, required / (self.k3 + self.k4 / self.phi),
                      (required - self.k4 * ops.sign(required)) / self.k3)
        self.integral = (s - e_dot - self.k1 * e) / self.k2


class PositionISMC(_TwoAxisLaw):
    """Integral sliding mode after [45], per horizontal axis."""

    def __init__(self, gains: PositionISMCGains, drag_coefficients: tuple[float, float], ops=SCALAR):
        self.gains, self.drag, self.ops = gains, tuple(drag_coefficients), ops
        self.reset()

    def _make_axes(self):
        g = self.gains
        return tuple(_ISMCAxis(g.k1[i], g.k2[i], g.k3[i], g.k4[i], g.boundary_layer, self.drag[i], self.ops)
                     for i in range(2))


# --- Cascaded PID (PX4 style) ------------------------------------------------------------------------


@dataclass(frozen=True)
class PositionPIDGains:
    position_gain: tuple[float, float] = (0.95, 0.95)  # [1/s], PX4 MPC_XY_P default
    velocity_gain: tuple[float, float] = (1.8, 1.8)  # [1/s], PX4 MPC_XY_VEL_P_ACC
    velocity_integral_gain: tuple[float, float] = (0.4, 0.4)  # [1/s^2], PX4 MPC_XY_VEL_I_ACC
    velocity_derivative_gain: tuple[float, float] = (0.2, 0.2)  # [-], PX4 MPC_XY_VEL_D_ACC
    integral_limit: tuple[float, float] = (5.0, 5.0)  # |I| [m/s^2]: chosen, above the 2 m/s^2 disturbance

    def __post_init__(self):
        for name in ("position_gain", "velocity_gain", "velocity_integral_gain", "velocity_derivative_gain",
                     "integral_limit"):
            _pair(name, getattr(self, name))
        if min(self.position_gain + self.velocity_gain) <= 0.0:
            raise ValueError("PID needs position_gain > 0 and velocity_gain > 0")
        if min(self.velocity_integral_gain + self.integral_limit) < 0.0:
            raise ValueError("PID needs velocity_integral_gain >= 0 and integral_limit >= 0")
        if not all(0.0 <= kd < 1.0 for kd in self.velocity_derivative_gain):
            raise ValueError("PID needs 0 <= velocity_derivative_gain < 1 (sampled D-term stability)")


class _PIDAxis:
    def __init__(self, kp, kv, ki, kd, limit, ops):
        self.kp, self.kv, self.ki, self.kd, self.limit, self.ops = kp, kv, ki, kd, limit, ops
        self.integral = 0.0
        self.previous_velocity = None

    def _velocity_error(self, chi, chi_dot, chi_d, chi_d_dot):
        return chi_d_dot - self.kp * (chi - chi_d) - chi_dot

    def update(self, chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot, dt):
        ev = self._velocity_error(chi, chi_dot, chi_d, chi_d_dot)
        derivative = 0.0 if self.previous_velocity is None else (chi_dot - self.previous_velocity) / dt
        v = chi_d_ddot + self.kv * ev + self.integral - self.kd * derivative
        self.integral = self.ops.clip(self.integral + dt * self.ki * ev, -self.limit, self.limit)
        self.previous_velocity = chi_dot
        return v

    def align(self, previous, chi, chi_dot, chi_d, chi_d_dot, chi_d_ddot):
        ev = self._velocity_error(chi, chi_dot, chi_d, chi_d_dot)
        self.integral = self.ops.clip(previous - chi_d_ddot - self.kv * ev, -self.limit, self.limit)
        self.previous_velocity = chi_dot


class PositionPID(_TwoAxisLaw):
    """Cascaded position P / velocity PID (PX4 style), per horizontal axis."""

    def __init__(self, gains: PositionPIDGains, ops=SCALAR):
        self.gains, self.ops = gains, ops
        self.reset()

    def _make_axes(self):
        g = self.gains
        return tuple(_PIDAxis(g.position_gain[i], g.velocity_gain[i], g.velocity_integral_gain[i],
                              g.velocity_derivative_gain[i], g.integral_limit[i], self.ops) for i in range(2))
