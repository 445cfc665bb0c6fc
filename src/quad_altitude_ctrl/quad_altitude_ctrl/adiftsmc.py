"""ADIFTSMC: adaptive double-loop integral fast terminal sliding mode altitude control (eqs 12-17).

Corrected reading (default; see docs/paper-notes.md, "Altitude"):

    sigma' = e' + beta sig^{q/r}(e),  sigma(0) = 0,  0 < q < r          (12, integral surface)
    S      = e' + lambda sigma                                          (12)
    Vz     = z_d'' - lambda (e' + beta sig^{q/r}(e))                    (14)
             - b3 z'                                                    (15)
             - (a0 + a1 |e| + a2 e'^2) sat(S / phi)                      (16)
    a_i'   = gamma_i (|S| w_i - tau a_i),  w = (1, |e|, e'^2)           (17), i = 0, 1, 2

On S = 0 the error obeys e'' = -lambda e' - lambda beta sig^{q/r}(e): damped and non-singular.

The printed reading (``surface_reading="printed"``) integrates sigma' = e + beta sig^{q/r}(e) and uses
Vz0 = z_d'' - lambda (e + beta sig^{q/r}(e)); on S = 0 it leaves e'' = -lambda (e + beta sig^{q/r}(e)),
an undamped oscillator, which is why it is not the default (a test shows it does not converge).

Additions the paper does not state: a boundary layer ``phi`` on sgn(S) (0 restores the pure sign), and an
upper bound on each adaptive gain (projection): with leakage alone, a2's e'^2 regressor can wind up
during a large transient.

Bumpless switch (``align``, not in the paper): the output is Vz = base - K sat(S/phi) with
K = a0 + a1 |e| + a2 e'^2, and sigma enters only through S = e' + lambda sigma. ``align`` raises a0 (within
its bound) if K is too small to reach the previous output, then sets sigma so that sat(S/phi) gives it
exactly; with phi = 0 (pure sign) it sets a0 so that K equals the needed magnitude and S to its sign.

Anti-windup (``anti_windup``, not in the paper; docs/paper-notes.md X3): when the inner loop could not
deliver the Vz of the last outer period, the last step of sigma and of each a_i is taken back where it
pushed Vz further in that direction (quad_common.axis_laws.taken_back). Vz falls as sigma grows (through
S inside sat(S/phi); -lambda K/phi inside the layer, 0 outside, never positive) and moves by
-w_i sat(S/phi) per unit of a_i: adaptation is frozen in the saturated direction, and the integral
surface does not wind up.

Hover-thrust estimate (``hover_thrust_time_constant`` tau, not in the paper; docs/paper-notes.md A8,
quad_altitude_ctrl.hover_thrust): the law's Vz is scaled to (Vz + g) / r - g with r the learned ratio of
delivered to commanded vertical specific force (m / m_true for a mass mismatch), so that the law acts on
the vehicle it was designed for. tau = 0 (the paper's law) returns the law's Vz unchanged. ``align`` and
``anti_windup`` take the scaled output (what the inner loop got) and convert.
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_altitude_ctrl.hover_thrust import HoverThrustEstimate
from quad_common.axis_laws import taken_back
from quad_common.gains import Gains, exponents, gain
from quad_common.law_api import AltitudeInputs, LawSpec
from quad_common.mathops import SCALAR
from quad_common.model import QuadrotorParams

SURFACE_READINGS = ("corrected", "printed")


@dataclass(frozen=True)
class ADIFTSMCGains(Gains):
    lambda_z: float = gain(50.0, "surface gain lambda_z", source="Table 1", low=0.0, low_open=True)
    beta_z: float = gain(0.1, "terminal gain beta_z", source="Table 1", low=0.0, low_open=True)
    exponent_q: float = gain(3.0, "numerator q of the fractional power q/r (0 < q < r)",
                             source="not stated: q/r = 3/5", low=0.0, low_open=True)
    exponent_r: float = gain(5.0, "denominator r of the fractional power q/r", source="not stated", low=0.0,
                             low_open=True)
    adaptation_rates: tuple[float, float, float] = gain((0.05, 0.02, 0.02), "gamma_0, gamma_1, gamma_2 of eq (17)",
                                                        source="Table 1", low=0.0)
    leakage: float = gain(0.01, "leakage tau of eq (17)", source="not stated", low=0.0)
    gain_limits: tuple[float, float, float] = gain((20.0, 20.0, 5.0), "upper bounds of the adaptive gains "
                                                   "(projection; a2 winds up otherwise)", source="not in the paper",
                                                   low=0.0)
    initial_gains: tuple[float, float, float] = gain((0.0, 0.0, 0.0), "initial adaptive gains a_i(0)",
                                                     source="not stated", low=0.0)
    boundary_layer: float = gain(0.05, "boundary layer phi of sat(S/phi); 0 = pure sign", unit="m/s",
                                 source="not in the paper (chattering)", low=0.0)
    surface_reading: str = gain("corrected", "eq (12) reading: corrected (damped) or printed (undamped on the "
                                "surface)", source="docs/paper-notes.md", choices=SURFACE_READINGS)

    hover_thrust_time_constant: float = gain(1.0, "time constant tau of the hover-thrust estimate that scales Vz "
                                             "(quad_altitude_ctrl.hover_thrust); 0 = off, the law's Vz as printed",
                                             unit="s", source="not in the paper (mass mismatch)", low=0.0)
    hover_thrust_range: tuple[float, float] = gain((0.5, 2.0), "bounds of the estimated ratio m / m_true of the "
                                                   "hover-thrust estimate", source="not in the paper", low=0.0,
                                                   low_open=True)

    rules = (exponents("exponent_q", "exponent_r", lambda q, r: 0.0 < q < r, "ADIFTSMC needs 0 < q < r"),
             lambda g: None if g.hover_thrust_range[0] <= 1.0 <= g.hover_thrust_range[1] else (
                 "hover_thrust_range", "must hold 1 (the nominal vehicle): low <= 1 <= high"))


class AltitudeADIFTSMC:
    """The altitude law. ``update`` is called once per outer-loop sample and returns Vz [m/s^2].
    ``set_gains`` keeps sigma and the adaptive gains a_i (clipped to the new ``gain_limits``)."""

    def __init__(self, gains: ADIFTSMCGains, drag_coefficient_b3: float, ops=SCALAR,
                 gravity: float = QuadrotorParams.gravity):
        self.gains = gains
        self.b3 = drag_coefficient_b3
        self.ops = ops
        self.hover_thrust = HoverThrustEstimate(gains.hover_thrust_time_constant, gains.hover_thrust_range, gravity,
                                                drag_coefficient_b3, ops)
        self.reset()

    def set_gains(self, gains: ADIFTSMCGains) -> None:
        self.gains = gains
        self.hover_thrust.configure(gains.hover_thrust_time_constant, gains.hover_thrust_range)
        self.adaptive_gains = tuple(self.ops.clip(a, 0.0, limit)
                                    for a, limit in zip(self.adaptive_gains, gains.gain_limits))
        self._step = None

    def reset(self) -> None:
        self.sigma = 0.0
        self.adaptive_gains = tuple(self.gains.initial_gains)
        self.surface = 0.0
        self._step = None  # (sigma, gains, direction, regressors) of the last update: what anti_windup may take back
        self.hover_thrust.reset()

    def update(self, inputs: AltitudeInputs, dt):
        g, ops, a = self.gains, self.ops, inputs.z
        z_dot, z_d_ddot = a.velocity, a.reference_acceleration
        e = a.position - a.reference
        e_dot = z_dot - a.reference_velocity
        shaped = g.beta_z * ops.sig(e, g.exponent_q / g.exponent_r)
        sigma_rate = (e_dot if g.surface_reading == "corrected" else e) + shaped
        surface = e_dot + g.lambda_z * self.sigma  # eq (12)
        a0, a1, a2 = self.adaptive_gains
        regressors = (1.0, abs(e), e_dot * e_dot)
        switching = a0 + a1 * regressors[1] + a2 * regressors[2]
        direction = ops.sat(surface / g.boundary_layer) if g.boundary_layer > 0.0 else ops.sign(surface)
        vz = z_d_ddot - g.lambda_z * sigma_rate - self.b3 * z_dot - switching * direction  # eqs (13)-(16)

        # Forward-Euler updates of the integral surface and the adaptive gains (eq 17), after use.
        self._step = (self.sigma, self.adaptive_gains, direction, regressors)
        self.sigma = self.sigma + dt * sigma_rate
        abs_s = abs(surface)
        self.adaptive_gains = tuple(
            ops.clip(a + dt * rate * (abs_s * w - g.leakage * a), 0.0, limit)
            for a, rate, w, limit in zip(self.adaptive_gains, g.adaptation_rates, regressors, g.gain_limits)
        )
        self.surface = surface
        return self.hover_thrust.scale(vz, z_dot, dt)

    def anti_windup(self, excess) -> None:
        """``excess`` = Vz commanded - Vz delivered over the last outer period (see the module docstring).
        The hover-thrust scale (r > 0) keeps its sign, so the law's own test needs no conversion."""
        self.hover_thrust.delivered(excess)
        if self._step is None:
            return
        sigma, gains, direction, regressors = self._step
        ops = self.ops
        self.sigma = taken_back(ops, sigma, self.sigma, -(self.sigma - sigma), excess)
        self.adaptive_gains = tuple(taken_back(ops, old, new, -(new - old) * w * direction, excess)
                                    for old, new, w in zip(gains, self.adaptive_gains, regressors))
        self._step = None

    def align(self, previous_vz, inputs: AltitudeInputs) -> None:
        """Seed sigma (and, if needed, a0) so that the next ``update`` with these inputs returns
        ``previous_vz`` (exact unless the needed a0 exceeds its bound: then the closest output)."""
        g, ops, a = self.gains, self.ops, inputs.z
        z_dot, z_d_ddot = a.velocity, a.reference_acceleration
        e = a.position - a.reference
        e_dot = z_dot - a.reference_velocity
        shaped = g.beta_z * ops.sig(e, g.exponent_q / g.exponent_r)
        sigma_rate = (e_dot if g.surface_reading == "corrected" else e) + shaped
        base = z_d_ddot - g.lambda_z * sigma_rate - self.b3 * z_dot
        self.hover_thrust.restart()  # the next update scales with the current estimate, uncorrected
        needed = base - self.hover_thrust.unscale(previous_vz)  # = K * direction(S)
        a0, a1, a2 = self.adaptive_gains
        state_part = a1 * abs(e) + a2 * e_dot * e_dot
        a0_needed = abs(needed) - state_part
        if g.boundary_layer > 0.0:
            a0 = ops.clip(ops.maximum(a0, a0_needed), 0.0, g.gain_limits[0])  # only ever raised
            k = a0 + state_part
            active = k > 1e-12
            direction = ops.where(active, ops.clip(needed / ops.where(active, k, 1.0), -1.0, 1.0), 0.0)
            surface = g.boundary_layer * direction
        else:
            a0 = ops.clip(a0_needed, 0.0, g.gain_limits[0])
            surface = 1e-6 * ops.sign(needed)  # any S with the sign of the needed term
        self.adaptive_gains = (a0, a1, a2)
        self.sigma = (surface - e_dot) / g.lambda_z
        self._step = None


LAW = LawSpec("adiftsmc", "adaptive double-loop integral fast terminal SMC (proposed, eqs 12-17)", ADIFTSMCGains,
              lambda gains, context: AltitudeADIFTSMC(gains, context.coefficients.b3, context.ops,
                                                      context.model.gravity))
