"""Baseline horizontal position laws the paper compares against (implementation notes, section 7;
docs/tuning.md for the gains): the per-axis laws of quad_common.axis_laws, the same ones the altitude
baselines fly (quad_altitude_ctrl.baselines), once per horizontal axis chi in {x, y} with the nominal
model's drag b1, b2: chi'' = b chi' + V + D (eqs 1-2). Every gain is a pair (x, y).

Interface (as RBFNNBC): ``reset()``, ``update(x, x_dot, y, y_dot, x_d, x_d_dot, x_d_ddot, y_d, y_d_dot,
y_d_ddot, dt) -> (Vx, Vy)`` and, for a bumpless runtime switch, ``align((Vx_prev, Vy_prev), x, x_dot, y,
y_dot, x_d, x_d_dot, x_d_ddot, y_d, y_d_dot, y_d_ddot)``, which aligns each axis law (forms, states and
alignment: quad_common.axis_laws).

* :class:`PositionAB`: adaptive backstepping after [40] (:class:`quad_common.axis_laws.ABAxis`);
* :class:`PositionISMC`: integral sliding mode after [45] (:class:`quad_common.axis_laws.ISMCAxis`);
* :class:`PositionPID`: the PX4-style cascaded PID (:class:`quad_common.axis_laws.PIDAxis`).
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.axis_laws import ABAxis, ISMCAxis, PIDAxis
from quad_common.mathops import SCALAR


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

    def anti_windup(self, excess) -> None:
        """``excess`` = (Vx, Vy) commanded - delivered: each axis law's own rule."""
        self.axes[0].anti_windup(excess[0])
        self.axes[1].anti_windup(excess[1])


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


class PositionAB(_TwoAxisLaw):
    """Adaptive backstepping after [40], per horizontal axis."""

    def __init__(self, gains: PositionABGains, drag_coefficients: tuple[float, float], ops=SCALAR):
        self.gains, self.drag, self.ops = gains, tuple(drag_coefficients), ops
        self.reset()

    def _make_axes(self):
        g = self.gains
        return tuple(ABAxis(g.c1[i], g.adaptation_rate[i], g.c2_initial[i], g.c2_max[i], self.drag[i], self.ops)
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


class PositionISMC(_TwoAxisLaw):
    """Integral sliding mode after [45], per horizontal axis."""

    def __init__(self, gains: PositionISMCGains, drag_coefficients: tuple[float, float], ops=SCALAR):
        self.gains, self.drag, self.ops = gains, tuple(drag_coefficients), ops
        self.reset()

    def _make_axes(self):
        g = self.gains
        return tuple(ISMCAxis(g.k1[i], g.k2[i], g.k3[i], g.k4[i], g.boundary_layer, self.drag[i], self.ops)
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


class PositionPID(_TwoAxisLaw):
    """Cascaded position P / velocity PID (PX4 style), per horizontal axis."""

    def __init__(self, gains: PositionPIDGains, ops=SCALAR):
        self.gains, self.ops = gains, ops
        self.reset()

    def _make_axes(self):
        g = self.gains
        return tuple(PIDAxis(g.position_gain[i], g.velocity_gain[i], g.velocity_integral_gain[i],
                              g.velocity_derivative_gain[i], g.integral_limit[i], self.ops) for i in range(2))
