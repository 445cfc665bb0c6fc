"""Backstepping nonsingular fast terminal sliding mode attitude control with observer compensation
(FDOBNFTSMC, eqs 42-47).

Per axis i in (phi, theta, psi), e = eta - eta_d (yaw error wrapped to [-pi, pi]):

    S = e + rho sig^q(e) + Lam sig^r(e'),   1 < r < 2,  q > r                                    (43)
    u = g^-1 [ -f(Omega) + eta_d'' - (Lam r)^-1 |e'|^{2-r} sgn(e') (1 + rho q |e|^{q-1})
               - mu1 - K S - Ups sig^{r/q}(S) ]                                                  (44)-(47)

Along this law S' = Lam r |e'|^{r-1} (D - mu1 - K S - Ups sig^{r/q}(S)), so with mu1 = D the surface is
reached in finite time. Deviations from the printed text (docs/paper-notes.md):
* (45) subtracts mu1 and (46) adds it back, cancelling the compensation; we keep exactly one -mu1
  (``compensation="printed"`` keeps both, so a user can see the observer do nothing);
* (45)'s extra term -(Lam r)^-1 |e'|^{1-r} e is singular at e' = 0 (exponent -2/3). It is dropped by
  default; ``singular_term_epsilon > 0`` includes it regularised as (|e'| + eps)^{1-r};
* g = diag(l/Ix, l/Iy, 1/Iz): the printed l/Iz contradicts eq (6)'s a3 = 1/Iz.
Table 1: rho = diag(5, 5, 8), Lam = I, q = 2, r = 5/3. K and Ups are not given; K = Ups = 10 I.
The law has no integrator or adaptive state, so ``align`` (bumpless switch) has nothing to seed.
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.gains import Gains, exponents, gain
from quad_common.law_api import AttitudeInputs, LawSpec
from quad_common.mathops import SCALAR
from quad_common.model import ModelCoefficients, rotational_drift

COMPENSATIONS = ("corrected", "printed")


@dataclass(frozen=True)
class NFTSMCGains(Gains):
    rho: tuple[float, float, float] = gain((5.0, 5.0, 8.0), "rho (phi, theta, psi)", source="Table 1", low=0.0,
                                           low_open=True)
    lam: tuple[float, float, float] = gain((1.0, 1.0, 1.0), "Lambda (phi, theta, psi)", source="Table 1", low=0.0,
                                           low_open=True)
    exponent_q: float = gain(2.0, "q of eq (43): q > r (at most 10: |e|^q of an angle error stays finite)",
                             source="Table 1", low=0.0, high=10.0, low_open=True)
    exponent_r: float = gain(5.0 / 3.0, "r of eq (43): 1 < r < 2", source="Table 1 (5/3)", low=1.0, high=2.0,
                             low_open=True, high_open=True)
    reaching_gain: tuple[float, float, float] = gain((10.0, 10.0, 10.0), "K of eq (47) (phi, theta, psi)",
                                                     source="not stated", low=0.0, low_open=True)
    terminal_gain: tuple[float, float, float] = gain((10.0, 10.0, 10.0), "Upsilon of eq (47) (phi, theta, psi)",
                                                     source="not stated", low=0.0)
    compensation: str = gain("corrected", "observer compensation: corrected (one -mu1) or printed (eqs 45 + 46: "
                             "mu1 cancels)", source="docs/paper-notes.md", choices=COMPENSATIONS)
    singular_term_epsilon: float = gain(0.0, "0 drops (45)'s |e'|^(1-r) e term, singular at e' = 0; > 0 "
                                        "regularises it", source="docs/paper-notes.md", low=0.0)

    rules = (exponents("exponent_q", "exponent_r", lambda q, r: 1.0 < r < 2.0 and q > r,
                       "NFTSM needs 1 < r < 2 and q > r"),)


class AttitudeNFTSMC:
    """The attitude law: returns the paper's inputs (u2, u3, u4)."""

    def __init__(self, gains: NFTSMCGains, coeffs: ModelCoefficients, ops=SCALAR):
        self.gains = gains
        self.coeffs = coeffs
        self.inv_input_gain = (1.0 / coeffs.a1, 1.0 / coeffs.a2, 1.0 / coeffs.a3)
        self.ops = ops
        self.surface = (0.0, 0.0, 0.0)

    def reset(self) -> None:
        self.surface = (0.0, 0.0, 0.0)

    def set_gains(self, gains: NFTSMCGains) -> None:
        """No state to keep: the next update uses the new gains."""
        self.gains = gains

    def align(self, previous_output, inputs: AttitudeInputs) -> None:
        """Bumpless switch: no integrator or adaptive state, so nothing to seed (the interface of every
        attitude law: ``align(previous_output, inputs)``)."""

    def anti_windup(self, excess) -> None:
        """No integrator or adaptive state, so nothing winds up (the interface of every attitude law:
        ``anti_windup((u2, u3, u4) commanded - delivered)``, called after the allocation of the tick)."""

    def update(self, inputs: AttitudeInputs, dt):
        """One inner tick: returns (u2, u3, u4). ``dt`` is the interval the command is held for (this law
        has no internal state to integrate; the argument keeps one interface for every attitude law)."""
        g, ops = self.gains, self.ops
        eta, omega, eta_d, eta_d_dot = inputs.eta, inputs.omega, inputs.eta_d, inputs.eta_d_dot
        eta_d_ddot, disturbance_estimate = inputs.eta_d_ddot, inputs.disturbance_estimate
        q, r = g.exponent_q, g.exponent_r
        drift = rotational_drift(self.coeffs, omega[0], omega[1], omega[2], inputs.rotor_relative_speed)
        compensation = 0.0 if g.compensation == "printed" else 1.0
        outputs, surfaces = [], []
        for i in range(3):
            e = eta[i] - eta_d[i]
            if i == 2:
                e = ops.wrap(e)
            e_dot = omega[i] - eta_d_dot[i]
            abs_e, abs_ed = abs(e), abs(e_dot)
            surface = e + g.rho[i] * ops.sig(e, q) + g.lam[i] * ops.sig(e_dot, r)  # eq (43)
            inv_lam_r = 1.0 / (g.lam[i] * r)
            equivalent = -inv_lam_r * abs_ed ** (2.0 - r) * ops.sign(e_dot) * (1.0 + g.rho[i] * q * abs_e ** (q - 1.0))
            if g.singular_term_epsilon > 0.0:
                equivalent = equivalent - inv_lam_r * (abs_ed + g.singular_term_epsilon) ** (1.0 - r) * e
            reaching = -g.reaching_gain[i] * surface - g.terminal_gain[i] * ops.sig(surface, r / q)  # eq (47)
            bracket = -drift[i] + eta_d_ddot[i] + equivalent - compensation * disturbance_estimate[i] + reaching
            outputs.append(self.inv_input_gain[i] * bracket)
            surfaces.append(surface)
        self.surface = tuple(surfaces)
        return tuple(outputs)


LAW = LawSpec("nftsmc", "backstepping nonsingular fast terminal SMC with observer compensation (proposed, eqs 42-47)",
              NFTSMCGains, lambda gains, context: AttitudeNFTSMC(gains, context.coefficients, context.ops))
