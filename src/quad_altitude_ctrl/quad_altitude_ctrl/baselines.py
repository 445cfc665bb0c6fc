"""Baseline altitude laws the paper compares against (implementation notes, section 7; docs/tuning.md for
the gains): the per-axis laws of quad_common.axis_laws on the altitude channel z'' = b3 z' + Vz + Dz
(eq 3), e = z - z_d. Each has the altitude loop's interface (quad_common.law_api): ``reset()``,
``update(inputs, dt) -> Vz``, ``align(previous_vz, inputs)`` for a bumpless runtime switch,
``anti_windup(excess)`` and ``set_gains(gains)``, which keeps the law's state (forms, states, alignment
and what a gain change keeps: quad_common.axis_laws).

* :class:`AltitudeAB`: adaptive backstepping after [40] (:class:`quad_common.axis_laws.ABAxis`);
* :class:`AltitudeISMC`: integral sliding mode after [45] (:class:`quad_common.axis_laws.ISMCAxis`);
* :class:`AltitudePID`: the PX4-style cascaded PID (:class:`quad_common.axis_laws.PIDAxis`).
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.axis_laws import ABAxis, ISMCAxis, PIDAxis
from quad_common.gains import Gains, at_most, gain
from quad_common.law_api import AltitudeInputs, LawSpec
from quad_common.mathops import SCALAR


class _OnZ:
    """An axis law of quad_common.axis_laws flown on the altitude channel: the loop's inputs unwrapped,
    and ``set_gains`` through the axis law's ``configure`` (``_axis_gains``: its arguments)."""

    def update(self, inputs: AltitudeInputs, dt):
        return super().update(inputs.z, dt)

    def align(self, previous_vz, inputs: AltitudeInputs) -> None:
        super().align(previous_vz, inputs.z)

    def set_gains(self, gains) -> None:
        self.gains = gains
        self.configure(*self._axis_gains(gains))

# --- Adaptive backstepping [40] ----------------------------------------------------------------------


@dataclass(frozen=True)
class AltitudeABGains(Gains):
    c1: float = gain(21.71, "backstepping gain c1 of alpha1 = z_d' - c1 e1", unit="1/s",
                     source="tuned (docs/tuning.md); start 3.227, notes sec. 7 (a public re-implementation of [40])",
                     low=0.0, low_open=True)
    adaptation_rate: float = gain(0.1, "gamma of c2hat' = gamma e2^2", source="notes sec. 7 (tuning kept it)", low=0.0)
    c2_initial: float = gain(40.0, "c2hat(0), start of the adaptive damping gain",
                             source="tuned (docs/tuning.md); start 10: not in [40], notes sec. 9: 0 is badly detuned",
                             low=0.0)
    c2_max: float = gain(50.0, "upper bound of c2hat (it only grows)", source="ours, not in [40]", low=0.0)

    rules = (at_most("c2_initial", "c2_max"),)


class AltitudeAB(_OnZ, ABAxis):
    """Adaptive backstepping altitude law after [40]; align seeds c2hat, its only state."""

    def __init__(self, gains: AltitudeABGains, drag_coefficient_b3: float, ops=SCALAR):
        self.gains, self.b3 = gains, drag_coefficient_b3
        super().__init__(*self._axis_gains(gains), ops)

    def _axis_gains(self, g):
        return g.c1, g.adaptation_rate, g.c2_initial, g.c2_max, self.b3


# --- Integral sliding mode [45] ----------------------------------------------------------------------


@dataclass(frozen=True)
class AltitudeISMCGains(Gains):
    k1: float = gain(45.25, "k1 of s = e' + k1 e + k2 int(e)", source="tuned (docs/tuning.md); start 4, notes sec. 7",
                     low=0.0, low_open=True)
    k2: float = gain(4.0, "k2 of s (integral gain)", source="notes sec. 7 starting gain", low=0.0, low_open=True)
    k3: float = gain(8.0, "k3: linear reaching gain on s", source="notes sec. 7 (tuning kept it)", low=0.0,
                     low_open=True)
    k4: float = gain(2.5, "k4: switching gain on sat(s/phi), above the disturbance bound 2",
                     source="notes sec. 7 (tuning kept it)", low=0.0)
    boundary_layer: float = gain(0.05, "phi of sat(s/phi)", unit="m/s", source="notes sec. 7 range 0.02-0.05",
                                 low=0.0, low_open=True)


class AltitudeISMC(_OnZ, ISMCAxis):
    """Integral sliding-mode altitude law after [45]; align seeds int(e), its only state (exactly)."""

    def __init__(self, gains: AltitudeISMCGains, drag_coefficient_b3: float, ops=SCALAR):
        self.gains, self.b3 = gains, drag_coefficient_b3
        super().__init__(*self._axis_gains(gains), ops)

    def _axis_gains(self, g):
        return g.k1, g.k2, g.k3, g.k4, g.boundary_layer, self.b3


# --- Cascaded PID (PX4 style) ------------------------------------------------------------------------


@dataclass(frozen=True)
class AltitudePIDGains(Gains):
    position_gain: float = gain(11.31, "position P -> velocity setpoint", unit="1/s",
                                source="tuned (docs/tuning.md); start 1.0, PX4 MPC_Z_P default", low=0.0, low_open=True)
    velocity_gain: float = gain(64.0, "velocity P -> acceleration", unit="1/s",
                                source="tuned (docs/tuning.md); start 4.0, PX4 MPC_Z_VEL_P_ACC default", low=0.0,
                                low_open=True)
    velocity_integral_gain: float = gain(32.0, "velocity I", unit="1/s^2",
                                         source="tuned (docs/tuning.md); start 2.0, PX4 MPC_Z_VEL_I_ACC default",
                                         low=0.0)
    # D on the backward-differenced velocity feeds back last sample's acceleration: -kd a_{k-1}.
    velocity_derivative_gain: float = gain(0.0, "velocity D on the measured velocity; < 1 for the sampled loop's "
                                           "stability", unit="-", source="PX4 MPC_Z_VEL_D_ACC default", low=0.0,
                                           high=1.0, high_open=True)
    integral_limit: float = gain(5.0, "clamp of the I term (anti-windup), above the 2 m/s^2 disturbance",
                                 unit="m/s^2", source="ours", low=0.0)


class AltitudePID(_OnZ, PIDAxis):
    """Cascaded P / PID altitude law (PX4 style); align seeds the velocity integrator (clamped)."""

    def __init__(self, gains: AltitudePIDGains, ops=SCALAR):
        self.gains = gains
        super().__init__(*self._axis_gains(gains), ops)

    @staticmethod
    def _axis_gains(g):
        return g.position_gain, g.velocity_gain, g.velocity_integral_gain, g.velocity_derivative_gain, g.integral_limit


AB = LawSpec("ab", "adaptive backstepping after [40] (baseline)", AltitudeABGains,
             lambda gains, context: AltitudeAB(gains, context.coefficients.b3, context.ops))
ISMC = LawSpec("ismc", "integral sliding mode after [45] (baseline)", AltitudeISMCGains,
               lambda gains, context: AltitudeISMC(gains, context.coefficients.b3, context.ops))
PID = LawSpec("pid", "cascaded position P / velocity PID, PX4 style (baseline)", AltitudePIDGains,
              lambda gains, context: AltitudePID(gains, context.ops))
