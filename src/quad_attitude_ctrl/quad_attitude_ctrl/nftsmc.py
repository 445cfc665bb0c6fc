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

from quad_common.mathops import SCALAR
from quad_common.model import ModelCoefficients, rotational_drift

COMPENSATIONS = ("corrected", "printed")


@dataclass(frozen=True)
class NFTSMCGains:
    rho: tuple[float, float, float] = (5.0, 5.0, 8.0)  # Table 1
    lam: tuple[float, float, float] = (1.0, 1.0, 1.0)  # Table 1 (Lambda)
    exponent_q: float = 2.0  # Table 1
    exponent_r: float = 5.0 / 3.0  # Table 1
    reaching_gain: tuple[float, float, float] = (10.0, 10.0, 10.0)  # K: not stated
    terminal_gain: tuple[float, float, float] = (10.0, 10.0, 10.0)  # Upsilon: not stated
    compensation: str = "corrected"
    singular_term_epsilon: float = 0.0

    def __post_init__(self):
        if not (1.0 < self.exponent_r < 2.0 and self.exponent_q > self.exponent_r):
            raise ValueError(f"NFTSM needs 1 < r < 2 and q > r, got q={self.exponent_q}, r={self.exponent_r}")
        if self.compensation not in COMPENSATIONS:
            raise ValueError(f"compensation must be one of {COMPENSATIONS}")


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

    def align(self, previous_output, *args) -> None:
        """Bumpless switch: no integrator or adaptive state, so nothing to seed (the interface of every
        attitude law: ``align(previous_output, *update_args_without_dt)``)."""

    def anti_windup(self, excess) -> None:
        """No integrator or adaptive state, so nothing winds up (the interface of every attitude law:
        ``anti_windup((u2, u3, u4) commanded - delivered)``, called after the allocation of the tick)."""

    def update(self, eta, omega, eta_d, eta_d_dot, eta_d_ddot, disturbance_estimate, rotor_relative_speed, dt):
        """One inner tick: returns (u2, u3, u4). ``dt`` is the interval the command is held for (this law
        has no internal state to integrate; the argument keeps one interface for every attitude law)."""
        g, ops = self.gains, self.ops
        q, r = g.exponent_q, g.exponent_r
        drift = rotational_drift(self.coeffs, omega[0], omega[1], omega[2], rotor_relative_speed)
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
