"""Baseline horizontal position laws the paper compares against (implementation notes, section 7;
docs/tuning.md for the gains): the per-axis laws of quad_common.axis_laws, the same ones the altitude
baselines fly (quad_altitude_ctrl.baselines), once per horizontal axis chi in {x, y} with the nominal
model's drag b1, b2: chi'' = b chi' + V + D (eqs 1-2). Every gain is a pair (x, y).

Interface (the position loop's, quad_common.law_api): ``reset()``, ``update(inputs, dt) -> (Vx, Vy)``,
``align((Vx_prev, Vy_prev), inputs)`` for a bumpless runtime switch, which aligns each axis law,
``anti_windup(excess)`` and ``set_gains(gains)``, which keeps each axis law's state (forms, states,
alignment and what a gain change keeps: quad_common.axis_laws).

* :class:`PositionAB`: adaptive backstepping after [40] (:class:`quad_common.axis_laws.ABAxis`);
* :class:`PositionISMC`: integral sliding mode after [45] (:class:`quad_common.axis_laws.ISMCAxis`);
* :class:`PositionPID`: the PX4-style cascaded PID (:class:`quad_common.axis_laws.PIDAxis`).
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.axis_laws import ABAxis, ISMCAxis, PIDAxis
from quad_common.gains import Gains, at_most, gain
from quad_common.law_api import LawSpec, PositionInputs
from quad_common.mathops import SCALAR


class _TwoAxisLaw:
    """(Vx, Vy) from two independent axis laws of class ``axis_law``, built with the arguments
    ``_axis_gains(gains, i)`` for axis i."""

    axis_law: type

    def _axis_gains(self, gains, i: int) -> tuple:
        raise NotImplementedError

    def reset(self) -> None:
        self.axes = tuple(self.axis_law(*self._axis_gains(self.gains, i), self.ops) for i in range(2))

    def set_gains(self, gains) -> None:
        """New gains; each axis law keeps its state (quad_common.axis_laws: ``configure``)."""
        self.gains = gains
        for i, axis in enumerate(self.axes):
            axis.configure(*self._axis_gains(gains, i))

    def update(self, inputs: PositionInputs, dt):
        return self.axes[0].update(inputs.x, dt), self.axes[1].update(inputs.y, dt)

    def align(self, previous_output, inputs: PositionInputs) -> None:
        self.axes[0].align(previous_output[0], inputs.x)
        self.axes[1].align(previous_output[1], inputs.y)

    def anti_windup(self, excess) -> None:
        """``excess`` = (Vx, Vy) commanded - delivered: each axis law's own rule."""
        self.axes[0].anti_windup(excess[0])
        self.axes[1].anti_windup(excess[1])


# --- Adaptive backstepping [40] ----------------------------------------------------------------------


def _pair(default, description, **kw):
    """A gain per horizontal axis (x, y)."""
    return gain(default, description + " (x, y)", low=kw.pop("low", 0.0), **kw)


@dataclass(frozen=True)
class PositionABGains(Gains):
    c1: tuple[float, float] = _pair((7.038, 7.038), "backstepping gain c1 of alpha1 = chi_d' - c1 e1", unit="1/s",
                                    source="tuned (docs/tuning.md); start 3.227, notes sec. 7 (public "
                                    "re-implementation of [40])", low_open=True)
    adaptation_rate: tuple[float, float] = _pair((0.1, 0.1), "gamma of c2hat' = gamma e2^2",
                                                 source="notes sec. 7 (tuning kept it)")
    c2_initial: tuple[float, float] = _pair((20.0, 20.0), "c2hat(0), start of the adaptive damping gain",
                                            source="tuned (docs/tuning.md); start 10: not in [40], notes sec. 9: 0 "
                                            "is badly detuned")
    c2_max: tuple[float, float] = _pair((50.0, 50.0), "upper bound of c2hat (it only grows)", source="ours")

    rules = (at_most("c2_initial", "c2_max"),)


class PositionAB(_TwoAxisLaw):
    """Adaptive backstepping after [40], per horizontal axis."""

    axis_law = ABAxis

    def __init__(self, gains: PositionABGains, drag_coefficients: tuple[float, float], ops=SCALAR):
        self.gains, self.drag, self.ops = gains, tuple(drag_coefficients), ops
        self.reset()

    def _axis_gains(self, g, i):
        return g.c1[i], g.adaptation_rate[i], g.c2_initial[i], g.c2_max[i], self.drag[i]


# --- Integral sliding mode [45] ----------------------------------------------------------------------


@dataclass(frozen=True)
class PositionISMCGains(Gains):
    k1: tuple[float, float] = _pair((8.0, 8.0), "k1 of s = e' + k1 e + k2 int(e)",
                                    source="tuned (docs/tuning.md); start 4, notes sec. 7", low_open=True)
    k2: tuple[float, float] = _pair((4.0, 4.0), "k2 of s (integral gain)", source="notes sec. 7 starting gain",
                                    low_open=True)
    k3: tuple[float, float] = _pair((4.0, 4.0), "k3: linear reaching gain on s",
                                    source="tuned (docs/tuning.md); start 8, notes sec. 7", low_open=True)
    k4: tuple[float, float] = _pair((1.25, 1.25), "k4: switching gain on sat(s/phi) (the k3 s term carries the "
                                    "rest)", source="tuned (docs/tuning.md); start 2.5, notes sec. 7")
    boundary_layer: float = gain(0.05, "phi of sat(s/phi)", unit="m/s", source="notes sec. 7 range 0.02-0.05",
                                 low=0.0, low_open=True)


class PositionISMC(_TwoAxisLaw):
    """Integral sliding mode after [45], per horizontal axis."""

    axis_law = ISMCAxis

    def __init__(self, gains: PositionISMCGains, drag_coefficients: tuple[float, float], ops=SCALAR):
        self.gains, self.drag, self.ops = gains, tuple(drag_coefficients), ops
        self.reset()

    def _axis_gains(self, g, i):
        return g.k1[i], g.k2[i], g.k3[i], g.k4[i], g.boundary_layer, self.drag[i]


# --- Cascaded PID (PX4 style) ------------------------------------------------------------------------


@dataclass(frozen=True)
class PositionPIDGains(Gains):
    position_gain: tuple[float, float] = _pair((15.2, 15.2), "position P -> velocity setpoint", unit="1/s",
                                               source="tuned (docs/tuning.md); start 0.95, PX4 MPC_XY_P default",
                                               low_open=True)
    velocity_gain: tuple[float, float] = _pair((14.4, 14.4), "velocity P -> acceleration", unit="1/s",
                                               source="tuned (docs/tuning.md); start 1.8, PX4 MPC_XY_VEL_P_ACC "
                                               "default", low_open=True)
    velocity_integral_gain: tuple[float, float] = _pair((6.4, 6.4), "velocity I", unit="1/s^2",
                                                        source="tuned (docs/tuning.md); start 0.4, PX4 "
                                                        "MPC_XY_VEL_I_ACC default")
    velocity_derivative_gain: tuple[float, float] = _pair((0.2, 0.2), "velocity D on the measured velocity; < 1 "
                                                          "for the sampled loop's stability", unit="-",
                                                          source="PX4 MPC_XY_VEL_D_ACC default", high=1.0,
                                                          high_open=True)
    integral_limit: tuple[float, float] = _pair((5.0, 5.0), "clamp of the I term (anti-windup), above the 2 m/s^2 "
                                                "disturbance", unit="m/s^2", source="ours")


class PositionPID(_TwoAxisLaw):
    """Cascaded position P / velocity PID (PX4 style), per horizontal axis."""

    axis_law = PIDAxis

    def __init__(self, gains: PositionPIDGains, ops=SCALAR):
        self.gains, self.ops = gains, ops
        self.reset()

    def _axis_gains(self, g, i):
        return (g.position_gain[i], g.velocity_gain[i], g.velocity_integral_gain[i], g.velocity_derivative_gain[i],
                g.integral_limit[i])


def _drag(context):
    c = context.coefficients
    return c.b1, c.b2


AB = LawSpec("ab", "adaptive backstepping after [40] (baseline)", PositionABGains,
             lambda gains, context: PositionAB(gains, _drag(context), context.ops))
ISMC = LawSpec("ismc", "integral sliding mode after [45] (baseline)", PositionISMCGains,
               lambda gains, context: PositionISMC(gains, _drag(context), context.ops))
PID = LawSpec("pid", "cascaded position P / velocity PID, PX4 style (baseline)", PositionPIDGains,
              lambda gains, context: PositionPID(gains, context.ops))
