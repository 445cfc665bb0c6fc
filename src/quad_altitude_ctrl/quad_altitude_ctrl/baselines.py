"""Baseline altitude laws the paper compares against, in their standard forms (implementation notes,
section 7; docs/tuning.md for the gains). Each shares the ADIFTSMC interface:
``reset()``, ``update(z, z_dot, z_d, z_d_dot, z_d_ddot, dt) -> Vz`` and, for a bumpless runtime switch,
``align(previous_vz, z, z_dot, z_d, z_d_dot, z_d_ddot)``: called with the arguments the first ``update``
after the switch will get, it seeds the law's integrator or adaptive state so that this first output
equals ``previous_vz`` (or comes as close as the state allows). States advance after use (forward Euler),
as in ADIFTSMC, so ``align`` followed by ``update`` returns the seeded output.

The plant's altitude channel is z'' = b3 z' + Vz + Dz (eq 3); e = z - z_d.

* :class:`AltitudeAB`: adaptive backstepping after [40] (Labbadi and Cherkaoui, Aerosp. Sci. Technol. 93
  (2019) 105306), as the notes give it::

      e1 = z - z_d,  alpha1 = z_d' - c1 e1,  e2 = z' - alpha1
      Vz = z_d'' - c1 (e2 - c1 e1) - b3 z' - e1 - c2hat e2,   c2hat' = gamma e2^2

  The closed loop is e1' = e2 - c1 e1, e2' = -e1 - c2hat e2 + Dz. c2hat only grows; it starts at
  ``c2_initial`` (the notes measured the literal start at 0 badly detuned) and is clipped at ``c2_max``.
* :class:`AltitudeISMC`: integral sliding mode after [45] (not identified; the notes' standard form)::

      s  = e' + k1 e + k2 int(e)
      Vz = z_d'' - b3 z' - k1 e' - k2 e - k3 s - k4 sat(s / phi)

  so that s' = -k3 s - k4 sat(s/phi) + Dz.
* :class:`AltitudePID`: the cascaded PID practitioners fly (PX4's multicopter position controller)::

      v_sp = z_d' - kp_pos e                              position P -> velocity setpoint
      ev   = v_sp - z'
      Vz   = z_d'' + kp_vel ev + I - kd_vel dz'/dt         velocity PID -> acceleration (+ z_d'' feedforward)
      I'   = ki_vel ev, |I| <= integral_limit               anti-windup: the integrator is clamped

  The derivative acts on the measured velocity (no setpoint kick), by a backward difference over the
  sample (0 on the first sample). Model-free, as practitioners use it: no drag term.
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.mathops import SCALAR

# Below this |regressor| an adaptive gain has no effect on the output, so align leaves it alone.
_ALIGN_TINY = 1e-9


def seeded_gain(ops, current, base, previous_output, regressor, low, high):
    """The adaptive gain k in ``output = base - k * regressor`` that reproduces ``previous_output``,
    clipped to [low, high] (the output is linear in k, so the clipped value is the closest achievable);
    ``current`` where the regressor is (almost) zero and k cannot change the output."""
    active = abs(regressor) > _ALIGN_TINY
    safe = ops.where(active, regressor, 1.0)
    return ops.where(active, ops.clip((base - previous_output) / safe, low, high), current)


def sliding_value_for(ops, required, k3, k4, phi):
    """The s that solves k3 s + k4 sat(s / phi) = required (strictly increasing, piecewise linear)."""
    edge = k3 * phi + k4  # the value at s = phi
    inside = required / (k3 + k4 / phi)
    outside = (required - k4 * ops.sign(required)) / k3
    return ops.where(abs(required) <= edge, inside, outside)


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


class AltitudeAB:
    """Adaptive backstepping altitude law after [40].

    align: seeds c2hat, the only state: c2hat = (rest - Vz_prev) / e2, clipped to [c2_initial, c2_max]
    (exact when that value lies in the range; otherwise the closest achievable output). Left unchanged
    when e2 = 0, where c2hat does not affect the output."""

    def __init__(self, gains: AltitudeABGains, drag_coefficient_b3: float, ops=SCALAR):
        self.gains = gains
        self.b3 = drag_coefficient_b3
        self.ops = ops
        self.reset()

    def reset(self) -> None:
        self.c2_hat = self.gains.c2_initial

    def _terms(self, z, z_dot, z_d, z_d_dot, z_d_ddot):
        c1 = self.gains.c1
        e1 = z - z_d
        e2 = z_dot - (z_d_dot - c1 * e1)
        rest = z_d_ddot - c1 * (e2 - c1 * e1) - self.b3 * z_dot - e1  # Vz without -c2hat e2
        return e2, rest

    def update(self, z, z_dot, z_d, z_d_dot, z_d_ddot, dt):
        g = self.gains
        e2, rest = self._terms(z, z_dot, z_d, z_d_dot, z_d_ddot)
        vz = rest - self.c2_hat * e2
        self.c2_hat = self.ops.minimum(self.c2_hat + dt * g.adaptation_rate * e2 * e2, g.c2_max)
        return vz

    def align(self, previous_vz, z, z_dot, z_d, z_d_dot, z_d_ddot) -> None:
        e2, rest = self._terms(z, z_dot, z_d, z_d_dot, z_d_ddot)
        self.c2_hat = seeded_gain(self.ops, self.c2_hat, rest, previous_vz, e2, self.gains.c2_initial,
                                  self.gains.c2_max)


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


class AltitudeISMC:
    """Integral sliding-mode altitude law after [45].

    align: seeds the integral int(e), the only state: the output is strictly decreasing in it, so the
    value that makes the first output equal Vz_prev always exists and is exact (s from the inverse of
    k3 s + k4 sat(s/phi), then int(e) = (s - e' - k1 e) / k2)."""

    def __init__(self, gains: AltitudeISMCGains, drag_coefficient_b3: float, ops=SCALAR):
        self.gains = gains
        self.b3 = drag_coefficient_b3
        self.ops = ops
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.surface = 0.0

    def _terms(self, z, z_dot, z_d, z_d_dot, z_d_ddot):
        g = self.gains
        e, e_dot = z - z_d, z_dot - z_d_dot
        rest = z_d_ddot - self.b3 * z_dot - g.k1 * e_dot - g.k2 * e  # Vz without the s terms
        return e, e_dot, rest

    def update(self, z, z_dot, z_d, z_d_dot, z_d_ddot, dt):
        g, ops = self.gains, self.ops
        e, e_dot, rest = self._terms(z, z_dot, z_d, z_d_dot, z_d_ddot)
        s = e_dot + g.k1 * e + g.k2 * self.integral
        vz = rest - g.k3 * s - g.k4 * ops.sat(s / g.boundary_layer)
        self.integral = self.integral + dt * e
        self.surface = s
        return vz

    def align(self, previous_vz, z, z_dot, z_d, z_d_dot, z_d_ddot) -> None:
        g = self.gains
        e, e_dot, rest = self._terms(z, z_dot, z_d, z_d_dot, z_d_ddot)
        s = sliding_value_for(self.ops, rest - previous_vz, g.k3, g.k4, g.boundary_layer)
        self.integral = (s - e_dot - g.k1 * e) / g.k2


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


class AltitudePID:
    """Cascaded P / PID altitude law (PX4 style).

    align: seeds the velocity integrator with Vz_prev minus the other terms, clamped to the integrator
    limit (exact inside it), and restarts the derivative (its first difference is 0)."""

    def __init__(self, gains: AltitudePIDGains, ops=SCALAR):
        self.gains = gains
        self.ops = ops
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0  # in acceleration units (the I term itself)
        self.previous_velocity = None

    def _velocity_error(self, z, z_dot, z_d, z_d_dot):
        velocity_setpoint = z_d_dot - self.gains.position_gain * (z - z_d)
        return velocity_setpoint - z_dot

    def update(self, z, z_dot, z_d, z_d_dot, z_d_ddot, dt):
        g, ops = self.gains, self.ops
        ev = self._velocity_error(z, z_dot, z_d, z_d_dot)
        derivative = 0.0 if self.previous_velocity is None else (z_dot - self.previous_velocity) / dt
        vz = z_d_ddot + g.velocity_gain * ev + self.integral - g.velocity_derivative_gain * derivative
        self.integral = ops.clip(self.integral + dt * g.velocity_integral_gain * ev, -g.integral_limit,
                                 g.integral_limit)
        self.previous_velocity = z_dot
        return vz

    def align(self, previous_vz, z, z_dot, z_d, z_d_dot, z_d_ddot) -> None:
        g = self.gains
        ev = self._velocity_error(z, z_dot, z_d, z_d_dot)
        self.integral = self.ops.clip(previous_vz - z_d_ddot - g.velocity_gain * ev, -g.integral_limit,
                                      g.integral_limit)
        self.previous_velocity = z_dot
