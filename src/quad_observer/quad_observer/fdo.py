"""Finite-time disturbance observer (eq 39) for the attitude subsystem (eq 38).

Per attitude axis, with the nominal drift f(Omega) and input gain g of eq (38):

    s0   = -h1 R^{1/3} sig^{2/3}(mu0 - Omega) + mu1 ;   mu0' = s0 + f(Omega) + g u
    s1   = -h2 R^{1/2} sig^{1/2}(mu1 - s0) + mu2    ;   mu1' = s1
    mu2' = -h3 R sgn(mu2 - s1)

mu1 estimates the lumped disturbance D_eta and mu2 its rate. This is Levant's second-order robust exact
differentiator run on the rate error (Shtessel et al., Automatica 2007). Corrections (docs/paper-notes.md):
the minus signs, which (39) drops and the error dynamics (41) need; and the gain order: Table 1 lists
(h1, h2, h3) = (1.5, 1.4, 2.6), which converges only reversed, i.e. 2.6 on the 2/3-power term, 1.4 on the
1/2-power term and 1.5 on the sign term (``gain_order="corrected"``, the default). ``"printed"`` applies
them as listed.

Discretisation: one forward-Euler step per measurement. At tick k the observer receives Omega_k and the
command u_{k-1} that the plant held over [t_{k-1}, t_k]; it first propagates its state across that
interval, then corrects with Omega_k. Sub-stepping with held inputs was measured to be worse.
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.gains import Gains, gain
from quad_common.law_api import ObserverInputs
from quad_common.mathops import SCALAR
from quad_common.model import ModelCoefficients, rotational_drift

GAIN_ORDERS = ("corrected", "printed")


@dataclass(frozen=True)
class ObserverGains(Gains):
    table_gains: tuple[float, float, float] = gain((1.5, 1.4, 2.6), "(h1, h2, h3) as printed", source="Table 1",
                                                   low=0.0, low_open=True)
    lipschitz: float = gain(24.0, "R (Table 1's L): bound on the disturbance's second derivative",
                            unit="rad/s^4", source="Table 1", low=0.0, low_open=True)
    gain_order: str = gain("corrected", "corrected (h3, h2, h1 on the 2/3, 1/2, sign terms) or printed (as listed)",
                           source="docs/paper-notes.md", choices=GAIN_ORDERS)

    def applied(self) -> tuple[float, float, float]:
        """Gains on the (2/3-power, 1/2-power, sign) terms."""
        h1, h2, h3 = self.table_gains
        return (h3, h2, h1) if self.gain_order == "corrected" else (h1, h2, h3)


class FiniteTimeObserver:
    """Three decoupled axes of eq (39). ``update`` returns (D_phi, D_theta, D_psi) estimates.
    ``set_gains`` keeps the observer's state (mu0, mu1, mu2 per axis)."""

    def __init__(self, gains: ObserverGains, coeffs: ModelCoefficients, ops=SCALAR):
        self.coeffs = coeffs
        self.input_gain = (coeffs.a1, coeffs.a2, coeffs.a3)
        self.ops = ops
        self.set_gains(gains)
        self.reset()

    def set_gains(self, gains: ObserverGains) -> None:
        self.gains = gains
        k1, k2, k3 = gains.applied()
        big_r = gains.lipschitz
        self.k = (k1 * big_r ** (1.0 / 3.0), k2 * big_r**0.5, k3 * big_r)

    def reset(self) -> None:
        self.mu = None  # (mu0, mu1, mu2) per axis, set from the first measurement
        self._rates = None  # (s0, s1, mu2') per axis from the last correction
        self._omega = None  # Omega at the last measurement
        self.estimate = (0.0, 0.0, 0.0)
        self.estimate_rate = (0.0, 0.0, 0.0)

    def update(self, inputs: ObserverInputs, dt):
        """One sample. ``inputs.held_input`` is (u2, u3, u4) applied since the previous sample (ignored on
        the first call); ``inputs.rotor_relative_speed`` is the Omega_r estimate for the same interval."""
        ops = self.ops
        omega, held_input, rotor_relative_speed = tuple(inputs.rates), inputs.held_input, inputs.rotor_relative_speed
        if self.mu is None:
            self.mu = [[omega[i], 0.0, 0.0] for i in range(3)]
        else:
            # f(Omega_{k-1}) with the Omega_r of the command held over [t_{k-1}, t_k].
            drift = rotational_drift(self.coeffs, *self._omega, rotor_relative_speed)
            for i in range(3):
                s0, s1, mu2_rate = self._rates[i]
                mu = self.mu[i]
                mu[0] = mu[0] + dt * (s0 + drift[i] + self.input_gain[i] * held_input[i])
                mu[1] = mu[1] + dt * s1
                mu[2] = mu[2] + dt * mu2_rate
        k1, k2, k3 = self.k
        rates = []
        for i in range(3):
            mu0, mu1, mu2 = self.mu[i]
            s0 = -k1 * ops.sig(mu0 - omega[i], 2.0 / 3.0) + mu1
            s1 = -k2 * ops.sig(mu1 - s0, 0.5) + mu2
            rates.append((s0, s1, -k3 * ops.sign(mu2 - s1)))
        self._rates = rates
        self._omega = omega
        self.estimate = (self.mu[0][1], self.mu[1][1], self.mu[2][1])
        self.estimate_rate = (self.mu[0][2], self.mu[1][2], self.mu[2][2])
        return self.estimate
