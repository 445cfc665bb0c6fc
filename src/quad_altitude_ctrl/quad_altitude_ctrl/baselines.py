"""Baseline altitude laws the paper compares against (implementation notes, section 7; docs/tuning.md for
the gains): the per-axis laws of quad_common.axis_laws on the altitude channel z'' = b3 z' + Vz + Dz
(eq 3), e = z - z_d. Each shares the ADIFTSMC interface: ``reset()``, ``update(z, z_dot, z_d, z_d_dot,
z_d_ddot, dt) -> Vz`` and, for a bumpless runtime switch, ``align(previous_vz, z, z_dot, z_d, z_d_dot,
z_d_ddot)`` (forms, states and alignment: quad_common.axis_laws).

* :class:`AltitudeAB`: adaptive backstepping after [40] (:class:`quad_common.axis_laws.ABAxis`);
* :class:`AltitudeISMC`: integral sliding mode after [45] (:class:`quad_common.axis_laws.ISMCAxis`);
* :class:`AltitudePID`: the PX4-style cascaded PID (:class:`quad_common.axis_laws.PIDAxis`).
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.axis_laws import ABAxis, ISMCAxis, PIDAxis
from quad_common.mathops import SCALAR

# --- Adaptive backstepping [40] ----------------------------------------------------------------------


@dataclass(frozen=True)
class AltitudeABGains:
    c1: float = 3.227  # notes sec. 7 (a public re-implementation of [40])
    adaptation_rate: float = 0.1  # gamma of c2hat' = gamma e2^2, notes sec. 7
    c2_initial: float = 10.0  # c2hat(0): not in [40]; notes sec. 9: 0 is badly detuned
    c2_max: float = 50.0  # upper bound of c2hat (c2hat only grows): not in [40]

    def __post_init__(self):
        if self.c1 <= 0.0:
            raise ValueError(f"AB needs c1 > 0, got {self.c1}")
        if self.adaptation_rate < 0.0 or self.c2_initial < 0.0:
            raise ValueError("AB needs adaptation_rate >= 0 and c2_initial >= 0")
        if not self.c2_initial <= self.c2_max:
            raise ValueError(f"AB needs c2_initial <= c2_max, got {self.c2_initial} > {self.c2_max}")


class AltitudeAB(ABAxis):
    """Adaptive backstepping altitude law after [40]; align seeds c2hat, its only state."""

    def __init__(self, gains: AltitudeABGains, drag_coefficient_b3: float, ops=SCALAR):
        self.gains = gains
        super().__init__(gains.c1, gains.adaptation_rate, gains.c2_initial, gains.c2_max, drag_coefficient_b3, ops)


# --- Integral sliding mode [45] ----------------------------------------------------------------------


@dataclass(frozen=True)
class AltitudeISMCGains:
    k1: float = 4.0  # notes sec. 7 starting gains
    k2: float = 4.0
    k3: float = 8.0
    k4: float = 2.5  # switching gain; exceeds |Dz| = 2 only with the k3 s term's help
    boundary_layer: float = 0.05  # phi of sat(s/phi); notes: 0.02-0.05

    def __post_init__(self):
        if min(self.k1, self.k2, self.k3, self.boundary_layer) <= 0.0 or self.k4 < 0.0:
            raise ValueError("ISMC needs k1, k2, k3, boundary_layer > 0 and k4 >= 0")


class AltitudeISMC(ISMCAxis):
    """Integral sliding-mode altitude law after [45]; align seeds int(e), its only state (exactly)."""

    def __init__(self, gains: AltitudeISMCGains, drag_coefficient_b3: float, ops=SCALAR):
        self.gains = gains
        super().__init__(gains.k1, gains.k2, gains.k3, gains.k4, gains.boundary_layer, drag_coefficient_b3, ops)


# --- Cascaded PID (PX4 style) ------------------------------------------------------------------------


@dataclass(frozen=True)
class AltitudePIDGains:
    position_gain: float = 1.0  # P of position -> velocity [1/s]; PX4 MPC_Z_P default
    velocity_gain: float = 4.0  # P of velocity -> acceleration [1/s]; PX4 MPC_Z_VEL_P_ACC
    velocity_integral_gain: float = 2.0  # I [1/s^2]; PX4 MPC_Z_VEL_I_ACC
    velocity_derivative_gain: float = 0.0  # D [-]; PX4 MPC_Z_VEL_D_ACC
    integral_limit: float = 5.0  # |I| bound [m/s^2] (anti-windup): chosen, above the 2 m/s^2 disturbance

    def __post_init__(self):
        if self.position_gain <= 0.0 or self.velocity_gain <= 0.0:
            raise ValueError("PID needs position_gain > 0 and velocity_gain > 0")
        if self.velocity_integral_gain < 0.0 or self.integral_limit < 0.0:
            raise ValueError("PID needs velocity_integral_gain >= 0 and integral_limit >= 0")
        if not 0.0 <= self.velocity_derivative_gain < 1.0:
            # D on the backward-differenced velocity feeds back last sample's acceleration: -kd a_{k-1}.
            raise ValueError("PID needs 0 <= velocity_derivative_gain < 1 (sampled D-term stability)")


class AltitudePID(PIDAxis):
    """Cascaded P / PID altitude law (PX4 style); align seeds the velocity integrator (clamped)."""

    def __init__(self, gains: AltitudePIDGains, ops=SCALAR):
        self.gains = gains
        super().__init__(gains.position_gain, gains.velocity_gain, gains.velocity_integral_gain,
                         gains.velocity_derivative_gain, gains.integral_limit, ops)
