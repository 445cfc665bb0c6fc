"""Baseline attitude laws the paper compares against, in their standard forms (implementation notes,
section 7; docs/tuning.md for the gains). Every gain is a triple (phi, theta, psi).

Interface (as the proposed NFTSMC): ``reset()``, ``update(eta, omega, eta_d, eta_d_dot, eta_d_ddot,
disturbance_estimate, rotor_relative_speed, dt) -> (u2, u3, u4)``. Per axis, e = eta - eta_d (yaw wrapped
to [-pi, pi]), e' = omega - eta_d'; the model-based laws use the nominal f(Omega) of eq (38)
(quad_common.model.rotational_drift) and u_i = a_i^-1 (desired angular acceleration), a = (l/Ix, l/Iy,
1/Iz). No baseline uses an observer: ``disturbance_estimate`` is ignored (their papers use none).

Bumpless switch: ``align((u2, u3, u4)_prev, eta, omega, eta_d, eta_d_dot, eta_d_ddot,
disturbance_estimate, rotor_relative_speed)`` is called with the arguments the first ``update`` after the
switch will get; it seeds the law's integrator or adaptive state so that this first output equals the
previous one (or comes as close as the state allows). States advance after use.

Anti-windup (not in [40] or [45]; docs/paper-notes.md T14): ``anti_windup((u2, u3, u4) commanded -
delivered)`` is called after the tick's allocation and takes back the tick's state step where it pushed
an input further into the saturation (quad_common.axis_laws.taken_back): ABFTSMC's khat, the PID's I
terms; BSMC has no state.

* :class:`AttitudeABFTSMC`, adaptive backstepping fast terminal SMC after [40] (Labbadi and Cherkaoui,
  Aerosp. Sci. Technol. 93 (2019) 105306)::

      s     = e' + alpha e + beta Phi(e),   Phi(e) = sig^{p/q}(e) if |e| > mu else e,   0 < p/q < 1
      u     = a^-1 [ -f + eta_d'' - (alpha + beta Phi'(e)) e' - e - khat tanh(s) ]
      khat' = gamma_eta |s|,   khat in [khat(0), khat_max]

  Phi'(e) = (p/q) |e|^{p/q - 1} on the power branch and 1 on the linear branch (the same branch as Phi,
  with |e| floored at mu inside the power so that neither branch is ever evaluated at e = 0): the notes'
  (p/q)|e|^{p/q-1}, which is singular at e = 0, is only used where |e| > mu. Along the law,
  s' = -e - khat tanh(s) + D. Phi jumps at |e| = mu (by mu^{p/q} - mu), as the notes' form has it.
  align: khat = (rest - a u_prev) / tanh(s), clipped to [khat(0), khat_max] (closest achievable output);
  unchanged where s = 0.
* :class:`AttitudeBSMC`, backstepping SMC after [45]::

      s = e' + c1 e,   u = a^-1 [ -f + eta_d'' - c1 e' - e - k s - eta_s sat(s / phi) ]

  so that s' = -e - k s - eta_s sat(s/phi) + D. No state: align does nothing.
* :class:`AttitudePID`, PX4-style cascade (angle P -> rate PID), model-free::

      rate_sp = eta_d' - kp_angle e                      (rate feedforward eta_d')
      er      = rate_sp - omega
      accel   = kp_rate er + I - kd_rate domega/dt,   I' = ki_rate er, |I| <= integral_limit
      u       = a^-1 accel

  D acts on the measured rate by backward difference (0 on the first tick). align: I = a u_prev -
  kp_rate er, clamped (exact inside the clamp); the derivative restarts.
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.axis_laws import seeded_gain, taken_back
from quad_common.mathops import SCALAR
from quad_common.model import ModelCoefficients, rotational_drift


def _triples(gains, names):
    for name in names:
        value = getattr(gains, name)
        if len(value) != 3:
            raise ValueError(f"{name} needs 3 values (phi, theta, psi), got {value!r}")


def _errors(ops, eta, omega, eta_d, eta_d_dot, i):
    e = eta[i] - eta_d[i]
    if i == 2:  # yaw: wrapped (a fixed axis index, not a value test)
        e = ops.wrap(e)
    return e, omega[i] - eta_d_dot[i]


class _ModelBased:
    def __init__(self, gains, coeffs: ModelCoefficients, ops):
        self.gains = gains
        self.coeffs = coeffs
        self.input_gain = (coeffs.a1, coeffs.a2, coeffs.a3)
        self.inv_input_gain = (1.0 / coeffs.a1, 1.0 / coeffs.a2, 1.0 / coeffs.a3)
        self.ops = ops


# --- Adaptive backstepping fast terminal SMC [40] -----------------------------------------------------


@dataclass(frozen=True)
class ABFTSMCGains:
    alpha: tuple[float, float, float] = (9.34, 9.34, 9.34)  # notes sec. 7 (public re-implementation)
    beta: tuple[float, float, float] = (0.2146, 0.2146, 0.2146)  # notes sec. 7
    exponent_p: float = 0.557  # p/q = 0.557, notes sec. 7 (q = 1)
    exponent_q: float = 1.0
    linear_zone: float = 0.01  # mu: Phi is linear for |e| <= mu, notes sec. 7
    adaptation_rate: tuple[float, float, float] = (17.45, 17.45, 17.45)  # gamma_eta, notes sec. 7
    initial_gain: tuple[float, float, float] = (2.5, 2.5, 2.5)  # khat(0): not stated; above |D| = 2
    gain_limit: tuple[float, float, float] = (50.0, 50.0, 50.0)  # khat bound: not stated (khat only grows)

    def __post_init__(self):
        _triples(self, ("alpha", "beta", "adaptation_rate", "initial_gain", "gain_limit"))
        if not (self.exponent_p > 0.0 and self.exponent_q > 0.0 and self.exponent_p / self.exponent_q < 1.0):
            raise ValueError(f"ABFTSMC needs 0 < p/q < 1, got p={self.exponent_p}, q={self.exponent_q}")
        if min(self.alpha) <= 0.0 or min(self.beta) < 0.0 or self.linear_zone <= 0.0:
            raise ValueError("ABFTSMC needs alpha > 0, beta >= 0 and linear_zone (mu) > 0")
        if min(self.adaptation_rate) < 0.0 or min(self.initial_gain) < 0.0:
            raise ValueError("ABFTSMC needs adaptation_rate >= 0 and initial_gain >= 0")
        if any(a > b for a, b in zip(self.initial_gain, self.gain_limit)):
            raise ValueError(f"ABFTSMC needs initial_gain <= gain_limit, got {self.initial_gain} > {self.gain_limit}")


class AttitudeABFTSMC(_ModelBased):
    """Adaptive backstepping fast terminal SMC after [40]."""

    def __init__(self, gains: ABFTSMCGains, coeffs: ModelCoefficients, ops=SCALAR):
        super().__init__(gains, coeffs, ops)
        self.reset()

    def reset(self) -> None:
        self.switching_gain = tuple(self.gains.initial_gain)  # khat per axis
        self.surface = (0.0, 0.0, 0.0)
        self._step = None  # (khat, tanh(s)) of the last update: what anti_windup may take back

    def _terms(self, eta, omega, eta_d, eta_d_dot, eta_d_ddot, rotor_relative_speed):
        """Per axis (s, rest): u_i = a_i^-1 (rest_i - khat_i tanh(s_i))."""
        g, ops = self.gains, self.ops
        ratio, mu = g.exponent_p / g.exponent_q, g.linear_zone
        drift = rotational_drift(self.coeffs, omega[0], omega[1], omega[2], rotor_relative_speed)
        out = []
        for i in range(3):
            e, e_dot = _errors(ops, eta, omega, eta_d, eta_d_dot, i)
            abs_e = abs(e)
            power = abs_e > mu
            floored = ops.maximum(abs_e, mu)  # the power branch is only used where |e| > mu
            shaped = ops.where(power, ops.sig(e, ratio), e)  # Phi(e)
            slope = ops.where(power, ratio * floored ** (ratio - 1.0), 1.0)  # Phi'(e), the same branch
            s = e_dot + g.alpha[i] * e + g.beta[i] * shaped
            rest = -drift[i] + eta_d_ddot[i] - (g.alpha[i] + g.beta[i] * slope) * e_dot - e
            out.append((s, rest))
        return out

    def update(self, eta, omega, eta_d, eta_d_dot, eta_d_ddot, disturbance_estimate, rotor_relative_speed, dt):
        g, ops = self.gains, self.ops
        outputs, gains, surfaces, slopes = [], [], [], []
        for i, (s, rest) in enumerate(self._terms(eta, omega, eta_d, eta_d_dot, eta_d_ddot, rotor_relative_speed)):
            k = self.switching_gain[i]
            slope = ops.tanh(s)
            outputs.append(self.inv_input_gain[i] * (rest - k * slope))
            gains.append(ops.minimum(k + dt * g.adaptation_rate[i] * abs(s), g.gain_limit[i]))
            surfaces.append(s)
            slopes.append(slope)
        self._step = (self.switching_gain, tuple(slopes))
        self.switching_gain = tuple(gains)
        self.surface = tuple(surfaces)
        return tuple(outputs)

    def anti_windup(self, excess) -> None:
        """Adaptation frozen in the saturated direction: du_i/dkhat_i = -tanh(s_i) / a_i."""
        if self._step is None:
            return
        gains, slopes = self._step
        self.switching_gain = tuple(taken_back(self.ops, old, new, -(new - old) * slope, e)
                                    for old, new, slope, e in zip(gains, self.switching_gain, slopes, excess))
        self._step = None

    def align(self, previous_output, eta, omega, eta_d, eta_d_dot, eta_d_ddot, disturbance_estimate,
              rotor_relative_speed) -> None:
        g, ops = self.gains, self.ops
        gains = []
        for i, (s, rest) in enumerate(self._terms(eta, omega, eta_d, eta_d_dot, eta_d_ddot, rotor_relative_speed)):
            # output = inv_input_gain (rest - k tanh s): the k that reproduces the previous output
            gains.append(seeded_gain(ops, self.switching_gain[i], rest, self.input_gain[i] * previous_output[i],
                                     ops.tanh(s), g.initial_gain[i], g.gain_limit[i]))
        self.switching_gain = tuple(gains)
        self._step = None


# --- Backstepping SMC [45] -----------------------------------------------------------------------------


@dataclass(frozen=True)
class BSMCGains:
    c1: tuple[float, float, float] = (10.0, 10.0, 10.0)  # notes sec. 7 starting gains
    k: tuple[float, float, float] = (10.0, 10.0, 10.0)
    eta_s: tuple[float, float, float] = (2.5, 2.5, 2.5)  # switching gain above |D| = 2
    boundary_layer: float = 0.02  # phi of sat(s/phi) [rad/s]; notes 0.02-0.05

    def __post_init__(self):
        _triples(self, ("c1", "k", "eta_s"))
        if min(self.c1) <= 0.0 or min(self.k) < 0.0 or min(self.eta_s) < 0.0 or self.boundary_layer <= 0.0:
            raise ValueError("BSMC needs c1 > 0, k >= 0, eta_s >= 0 and boundary_layer > 0")


class AttitudeBSMC(_ModelBased):
    """Backstepping sliding-mode attitude law after [45]. Stateless: ``align`` does nothing."""

    def __init__(self, gains: BSMCGains, coeffs: ModelCoefficients, ops=SCALAR):
        super().__init__(gains, coeffs, ops)
        self.reset()

    def reset(self) -> None:
        self.surface = (0.0, 0.0, 0.0)

    def update(self, eta, omega, eta_d, eta_d_dot, eta_d_ddot, disturbance_estimate, rotor_relative_speed, dt):
        g, ops = self.gains, self.ops
        drift = rotational_drift(self.coeffs, omega[0], omega[1], omega[2], rotor_relative_speed)
        outputs, surfaces = [], []
        for i in range(3):
            e, e_dot = _errors(ops, eta, omega, eta_d, eta_d_dot, i)
            s = e_dot + g.c1[i] * e
            accel = (-drift[i] + eta_d_ddot[i] - g.c1[i] * e_dot - e - g.k[i] * s
                     - g.eta_s[i] * ops.sat(s / g.boundary_layer))
            outputs.append(self.inv_input_gain[i] * accel)
            surfaces.append(s)
        self.surface = tuple(surfaces)
        return tuple(outputs)

    def align(self, previous_output, *args) -> None:
        """No integrator or adaptive state: nothing to seed."""

    def anti_windup(self, excess) -> None:
        """No integrator or adaptive state: nothing winds up."""


# --- Cascaded PID (PX4 style) -------------------------------------------------------------------------


@dataclass(frozen=True)
class AttitudePIDGains:
    angle_gain: tuple[float, float, float] = (6.5, 6.5, 2.8)  # [1/s], PX4 MC_ROLL_P, MC_PITCH_P, MC_YAW_P
    rate_gain: tuple[float, float, float] = (30.0, 30.0, 30.0)  # [1/s]: chosen (rate loop ~5x the angle loop)
    rate_integral_gain: tuple[float, float, float] = (40.0, 40.0, 40.0)  # [1/s^2]: PX4's I/P ratio (0.2/0.15)
    rate_derivative_gain: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [-]: no rotor dynamics to damp
    integral_limit: tuple[float, float, float] = (10.0, 10.0, 10.0)  # |I| [rad/s^2]: above |D| = 2

    def __post_init__(self):
        _triples(self, ("angle_gain", "rate_gain", "rate_integral_gain", "rate_derivative_gain", "integral_limit"))
        if min(self.angle_gain + self.rate_gain) <= 0.0:
            raise ValueError("PID needs angle_gain > 0 and rate_gain > 0")
        if min(self.rate_integral_gain + self.integral_limit) < 0.0:
            raise ValueError("PID needs rate_integral_gain >= 0 and integral_limit >= 0")
        if not all(0.0 <= kd < 1.0 for kd in self.rate_derivative_gain):
            raise ValueError("PID needs 0 <= rate_derivative_gain < 1 (sampled D-term stability)")


class AttitudePID(_ModelBased):
    """Angle P -> rate PID attitude law (PX4 style), times g^-1."""

    def __init__(self, gains: AttitudePIDGains, coeffs: ModelCoefficients, ops=SCALAR):
        super().__init__(gains, coeffs, ops)
        self.reset()

    def reset(self) -> None:
        self.integral = (0.0, 0.0, 0.0)  # the I terms [rad/s^2]
        self.previous_rate = None
        self._step = None  # the I terms before the last update

    def _rate_errors(self, eta, omega, eta_d, eta_d_dot):
        out = []
        for i in range(3):
            e, _ = _errors(self.ops, eta, omega, eta_d, eta_d_dot, i)
            out.append(eta_d_dot[i] - self.gains.angle_gain[i] * e - omega[i])
        return out

    def update(self, eta, omega, eta_d, eta_d_dot, eta_d_ddot, disturbance_estimate, rotor_relative_speed, dt):
        g, ops = self.gains, self.ops
        outputs, integral = [], []
        for i, er in enumerate(self._rate_errors(eta, omega, eta_d, eta_d_dot)):
            derivative = 0.0 if self.previous_rate is None else (omega[i] - self.previous_rate[i]) / dt
            accel = g.rate_gain[i] * er + self.integral[i] - g.rate_derivative_gain[i] * derivative
            outputs.append(self.inv_input_gain[i] * accel)
            integral.append(ops.clip(self.integral[i] + dt * g.rate_integral_gain[i] * er, -g.integral_limit[i],
                                     g.integral_limit[i]))
        self._step = self.integral
        self.integral = tuple(integral)
        self.previous_rate = tuple(omega)
        return tuple(outputs)

    def anti_windup(self, excess) -> None:
        """Conditional integration per axis, as PX4's rate controller does with the allocator's saturation
        flags: du_i/dI_i = 1 / a_i > 0."""
        if self._step is None:
            return
        self.integral = tuple(taken_back(self.ops, old, new, new - old, e)
                              for old, new, e in zip(self._step, self.integral, excess))
        self._step = None

    def align(self, previous_output, eta, omega, eta_d, eta_d_dot, eta_d_ddot, disturbance_estimate,
              rotor_relative_speed) -> None:
        g, ops = self.gains, self.ops
        self.integral = tuple(
            ops.clip(self.input_gain[i] * previous_output[i] - g.rate_gain[i] * er, -g.integral_limit[i],
                     g.integral_limit[i])
            for i, er in enumerate(self._rate_errors(eta, omega, eta_d, eta_d_dot)))
        self.previous_rate = tuple(omega)
        self._step = None
