"""Baseline attitude laws the paper compares against, in their standard forms (implementation notes,
section 7; docs/tuning.md for the gains). Every gain is a triple (phi, theta, psi).

Interface (the attitude loop's, quad_common.law_api, as the proposed NFTSMC): ``reset()``,
``update(inputs, dt) -> (u2, u3, u4)`` (inputs: a quad_common.law_api.AttitudeInputs), ``set_gains``
(state kept: khat clipped to the new bounds, the PID's I terms clamped to the new limits). Per axis,
e = eta - eta_d (yaw wrapped to [-pi, pi]), e' = omega - eta_d'; the model-based laws use the nominal
f(Omega) of eq (38) (quad_common.model.rotational_drift) and u_i = a_i^-1 (desired angular
acceleration), a = (l/Ix, l/Iy, 1/Iz). No baseline uses an observer: ``disturbance_estimate`` is
ignored (their papers use none).

Bumpless switch: ``align((u2, u3, u4)_prev, inputs)`` is called with the inputs the first ``update``
after the switch will get; it seeds the law's integrator or adaptive state so that this first output
equals the previous one (or comes as close as the state allows). States advance after use.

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
from quad_common.gains import Gains, at_most, exponents, gain
from quad_common.law_api import AttitudeInputs, LawSpec
from quad_common.mathops import SCALAR
from quad_common.model import ModelCoefficients, rotational_drift


def _triple(default, description, **kw):
    """A gain per attitude axis (phi, theta, psi)."""
    return gain(default, description + " (phi, theta, psi)", low=kw.pop("low", 0.0), **kw)


def _errors(ops, inputs: AttitudeInputs, i):
    e = inputs.eta[i] - inputs.eta_d[i]
    if i == 2:  # yaw: wrapped (a fixed axis index, not a value test)
        e = ops.wrap(e)
    return e, inputs.omega[i] - inputs.eta_d_dot[i]


def _drift(coeffs, inputs: AttitudeInputs):
    omega = inputs.omega
    return rotational_drift(coeffs, omega[0], omega[1], omega[2], inputs.rotor_relative_speed)


class _ModelBased:
    def __init__(self, gains, coeffs: ModelCoefficients, ops):
        self.gains = gains
        self.coeffs = coeffs
        self.input_gain = (coeffs.a1, coeffs.a2, coeffs.a3)
        self.inv_input_gain = (1.0 / coeffs.a1, 1.0 / coeffs.a2, 1.0 / coeffs.a3)
        self.ops = ops

    def set_gains(self, gains) -> None:
        self.gains = gains
        self._keep_state_within(gains)

    def _keep_state_within(self, gains) -> None:
        """Bring the kept state within the new gains' bounds (stateless laws: nothing)."""


# --- Adaptive backstepping fast terminal SMC [40] -----------------------------------------------------


@dataclass(frozen=True)
class ABFTSMCGains(Gains):
    alpha: tuple[float, float, float] = _triple((37.36, 37.36, 37.36), "linear surface gain alpha of s = e' + "
                                                "alpha e + beta Phi(e)", source="tuned (docs/tuning.md); start "
                                                "9.34, notes sec. 7 (public re-implementation of [40])",
                                                low_open=True)
    beta: tuple[float, float, float] = _triple((0.2146, 0.2146, 0.2146), "terminal surface gain beta",
                                               source="notes sec. 7")
    exponent_p: float = gain(0.557, "p of the fractional power p/q (0 < p/q < 1)", source="notes sec. 7", low=0.0,
                             low_open=True)
    exponent_q: float = gain(1.0, "q of the fractional power p/q", source="notes sec. 7", low=0.0, low_open=True)
    linear_zone: float = gain(0.01, "mu: Phi(e) = e for |e| <= mu (no singular power near 0)", unit="rad",
                              source="notes sec. 7", low=0.0, low_open=True)
    adaptation_rate: tuple[float, float, float] = _triple((69.8, 69.8, 69.8), "gamma_eta of khat' = gamma_eta |s|",
                                                          source="tuned (docs/tuning.md); start 17.45, notes sec. 7")
    initial_gain: tuple[float, float, float] = _triple((5.0, 5.0, 5.0), "khat(0), start of the adaptive switching "
                                                       "gain", unit="rad/s^2", source="tuned (docs/tuning.md); start "
                                                       "2.5 (not stated; above the disturbance bound 2)")
    gain_limit: tuple[float, float, float] = _triple((50.0, 50.0, 50.0), "upper bound of khat (it only grows)",
                                                     unit="rad/s^2", source="ours, not stated")

    rules = (exponents("exponent_p", "exponent_q", lambda p, q: 0.0 < p / q < 1.0, "ABFTSMC needs 0 < p/q < 1"),
             at_most("initial_gain", "gain_limit"))


class AttitudeABFTSMC(_ModelBased):
    """Adaptive backstepping fast terminal SMC after [40]."""

    def __init__(self, gains: ABFTSMCGains, coeffs: ModelCoefficients, ops=SCALAR):
        super().__init__(gains, coeffs, ops)
        self.reset()

    def reset(self) -> None:
        self.switching_gain = tuple(self.gains.initial_gain)  # khat per axis
        self.surface = (0.0, 0.0, 0.0)
        self._step = None  # (khat, tanh(s)) of the last update: what anti_windup may take back

    def _keep_state_within(self, gains) -> None:
        self.switching_gain = tuple(self.ops.clip(k, low, high) for k, low, high in
                                    zip(self.switching_gain, gains.initial_gain, gains.gain_limit))
        self._step = None

    def _terms(self, inputs: AttitudeInputs):
        """Per axis (s, rest): u_i = a_i^-1 (rest_i - khat_i tanh(s_i))."""
        g, ops = self.gains, self.ops
        ratio, mu = g.exponent_p / g.exponent_q, g.linear_zone
        drift = _drift(self.coeffs, inputs)
        eta_d_ddot = inputs.eta_d_ddot
        out = []
        for i in range(3):
            e, e_dot = _errors(ops, inputs, i)
            abs_e = abs(e)
            power = abs_e > mu
            floored = ops.maximum(abs_e, mu)  # the power branch is only used where |e| > mu
            shaped = ops.where(power, ops.sig(e, ratio), e)  # Phi(e)
            slope = ops.where(power, ratio * floored ** (ratio - 1.0), 1.0)  # Phi'(e), the same branch
            s = e_dot + g.alpha[i] * e + g.beta[i] * shaped
            rest = -drift[i] + eta_d_ddot[i] - (g.alpha[i] + g.beta[i] * slope) * e_dot - e
            out.append((s, rest))
        return out

    def update(self, inputs: AttitudeInputs, dt):
        g, ops = self.gains, self.ops
        outputs, gains, surfaces, slopes = [], [], [], []
        for i, (s, rest) in enumerate(self._terms(inputs)):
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

    def align(self, previous_output, inputs: AttitudeInputs) -> None:
        g, ops = self.gains, self.ops
        gains = []
        for i, (s, rest) in enumerate(self._terms(inputs)):
            # output = inv_input_gain (rest - k tanh s): the k that reproduces the previous output
            gains.append(seeded_gain(ops, self.switching_gain[i], rest, self.input_gain[i] * previous_output[i],
                                     ops.tanh(s), g.initial_gain[i], g.gain_limit[i]))
        self.switching_gain = tuple(gains)
        self._step = None


# --- Backstepping SMC [45] -----------------------------------------------------------------------------


@dataclass(frozen=True)
class BSMCGains(Gains):
    c1: tuple[float, float, float] = _triple((20.0, 20.0, 20.0), "c1 of s = e' + c1 e", unit="1/s",
                                             source="tuned (docs/tuning.md); start 10, notes sec. 7", low_open=True)
    k: tuple[float, float, float] = _triple((20.0, 20.0, 20.0), "k: linear reaching gain on s", unit="1/s",
                                            source="tuned (docs/tuning.md); start 10, notes sec. 7")
    eta_s: tuple[float, float, float] = _triple((1.768, 1.768, 1.768), "eta_s: switching gain on sat(s/phi) (k s "
                                                "carries the rest of |D| = 2)", unit="rad/s^2",
                                                source="tuned (docs/tuning.md); start 2.5, notes sec. 7")
    boundary_layer: float = gain(0.02, "phi of sat(s/phi)", unit="rad/s", source="notes sec. 7 range 0.02-0.05",
                                 low=0.0, low_open=True)


class AttitudeBSMC(_ModelBased):
    """Backstepping sliding-mode attitude law after [45]. Stateless: ``align`` does nothing."""

    def __init__(self, gains: BSMCGains, coeffs: ModelCoefficients, ops=SCALAR):
        super().__init__(gains, coeffs, ops)
        self.reset()

    def reset(self) -> None:
        self.surface = (0.0, 0.0, 0.0)

    def update(self, inputs: AttitudeInputs, dt):
        g, ops = self.gains, self.ops
        drift = _drift(self.coeffs, inputs)
        eta_d_ddot = inputs.eta_d_ddot
        outputs, surfaces = [], []
        for i in range(3):
            e, e_dot = _errors(ops, inputs, i)
            s = e_dot + g.c1[i] * e
            accel = (-drift[i] + eta_d_ddot[i] - g.c1[i] * e_dot - e - g.k[i] * s
                     - g.eta_s[i] * ops.sat(s / g.boundary_layer))
            outputs.append(self.inv_input_gain[i] * accel)
            surfaces.append(s)
        self.surface = tuple(surfaces)
        return tuple(outputs)

    def align(self, previous_output, inputs: AttitudeInputs) -> None:
        """No integrator or adaptive state: nothing to seed."""

    def anti_windup(self, excess) -> None:
        """No integrator or adaptive state: nothing winds up."""


# --- Cascaded PID (PX4 style) -------------------------------------------------------------------------


@dataclass(frozen=True)
class AttitudePIDGains(Gains):
    angle_gain: tuple[float, float, float] = _triple((52.0, 52.0, 22.4), "angle P -> rate setpoint", unit="1/s",
                                                     source="tuned (docs/tuning.md); start PX4 MC_ROLL_P, MC_PITCH_P, "
                                                     "MC_YAW_P (6.5, 6.5, 2.8)", low_open=True)
    rate_gain: tuple[float, float, float] = _triple((240.0, 240.0, 240.0), "rate P -> angular acceleration",
                                                    unit="1/s", source="tuned (docs/tuning.md); start 30 (ours: PX4's "
                                                    "rate gains are in normalised torque)", low_open=True)
    rate_integral_gain: tuple[float, float, float] = _triple((40.0, 40.0, 40.0), "rate I", unit="1/s^2",
                                                             source="ours: PX4's rate I/P ratio x 30 (tuning kept it)")
    rate_derivative_gain: tuple[float, float, float] = _triple((0.0, 0.0, 0.0), "rate D on the measured rate; < 1 "
                                                               "for the sampled loop's stability", unit="-",
                                                               source="ours: the model has no rotor dynamics for D "
                                                               "to damp", high=1.0, high_open=True)
    integral_limit: tuple[float, float, float] = _triple((10.0, 10.0, 10.0), "clamp of the I term (anti-windup), "
                                                         "above the disturbance bound 2", unit="rad/s^2",
                                                         source="ours")


class AttitudePID(_ModelBased):
    """Angle P -> rate PID attitude law (PX4 style), times g^-1."""

    def __init__(self, gains: AttitudePIDGains, coeffs: ModelCoefficients, ops=SCALAR):
        super().__init__(gains, coeffs, ops)
        self.reset()

    def reset(self) -> None:
        self.integral = (0.0, 0.0, 0.0)  # the I terms [rad/s^2]
        self.previous_rate = None
        self._step = None  # the I terms before the last update

    def _keep_state_within(self, gains) -> None:
        self.integral = tuple(self.ops.clip(i, -limit, limit) for i, limit in zip(self.integral, gains.integral_limit))
        self._step = None

    def _rate_errors(self, inputs: AttitudeInputs):
        out = []
        for i in range(3):
            e, _ = _errors(self.ops, inputs, i)
            out.append(inputs.eta_d_dot[i] - self.gains.angle_gain[i] * e - inputs.omega[i])
        return out

    def update(self, inputs: AttitudeInputs, dt):
        g, ops = self.gains, self.ops
        omega = inputs.omega
        outputs, integral = [], []
        for i, er in enumerate(self._rate_errors(inputs)):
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

    def align(self, previous_output, inputs: AttitudeInputs) -> None:
        g, ops = self.gains, self.ops
        self.integral = tuple(
            ops.clip(self.input_gain[i] * previous_output[i] - g.rate_gain[i] * er, -g.integral_limit[i],
                     g.integral_limit[i])
            for i, er in enumerate(self._rate_errors(inputs)))
        self.previous_rate = tuple(inputs.omega)
        self._step = None


ABFTSMC = LawSpec("abftsmc", "adaptive backstepping fast terminal SMC after [40] (baseline, no observer)",
                  ABFTSMCGains, lambda gains, context: AttitudeABFTSMC(gains, context.coefficients, context.ops))
BSMC = LawSpec("bsmc", "backstepping SMC after [45] (baseline, no observer)", BSMCGains,
               lambda gains, context: AttitudeBSMC(gains, context.coefficients, context.ops))
PID = LawSpec("pid", "angle P / rate PID, PX4 style (baseline, no observer)", AttitudePIDGains,
              lambda gains, context: AttitudePID(gains, context.coefficients, context.ops))
