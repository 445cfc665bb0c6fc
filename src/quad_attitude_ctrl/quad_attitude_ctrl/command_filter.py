"""Second-order command filter: the derivatives of phi_d and theta_d that the attitude law needs.

The paper uses eta_d' and eta_d'' in (45) but never says how they are made for the computed angles
phi_d, theta_d. Each angle passes through x'' = w_n^2 (u - x) - 2 zeta w_n x', discretised exactly for a
zero-order-hold input (the matrix exponential, computed once), so the filter is exact at any rate.
At tick k the filter advances one step with u_k held and outputs the state (x, x') at t_k and the mean
acceleration over [t_k, t_k+1], (x'_{k+1} - x'_k) / dt: the feedforward that matches the interval over
which the attitude command is held (the instantaneous x'' jumps by w_n^2 du at every input step).
The first input initialises the filter at rest on that value (bumpless start).
Default w_n = 40 rad/s, zeta = 0.9 (notes: w_n = 20 diverged in closed loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CommandFilterGains:
    natural_frequency: float = 40.0  # w_n [rad/s]
    damping: float = 0.9  # zeta

    def __post_init__(self):
        if self.natural_frequency <= 0.0 or self.damping <= 0.0:
            raise ValueError("command filter needs positive natural frequency and damping")


def zoh_discretize(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of x_{k+1} = Phi x_k + Gamma u_k for x' = A x + B u with u held over dt.

    exp([[A, B], [0, 0]] dt) by scaling and squaring of a Taylor series: ample for the 3x3 case here."""
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a * dt
    m[:n, n] = b * dt
    squarings = max(0, int(math.ceil(math.log2(max(np.abs(m).sum(axis=1).max(), 1e-300)))) + 1)
    m = m / (2**squarings)
    result, term = np.eye(n + 1), np.eye(n + 1)
    for k in range(1, 20):
        term = term @ m / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result[:n, :n], result[:n, n]


class CommandFilter:
    """One filtered channel (one angle)."""

    def __init__(self, gains: CommandFilterGains, dt: float):
        w, z = gains.natural_frequency, gains.damping
        self.inv_dt = 1.0 / dt
        phi, gamma = zoh_discretize(np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]]), np.array([0.0, w * w]), dt)
        # Plain floats: the update runs every tick on the scalar path.
        (self.p11, self.p12), (self.p21, self.p22) = phi.tolist()
        self.g1, self.g2 = gamma.tolist()
        self.reset()

    def reset(self) -> None:
        self.value = None
        self.rate = 0.0

    def update(self, command):
        """Return (value, rate, mean acceleration) at this tick, advancing one step with ``command`` held."""
        if self.value is None:
            self.value, self.rate = command, 0.0 * command
        x, v = self.value, self.rate
        self.value = self.p11 * x + self.p12 * v + self.g1 * command
        self.rate = self.p21 * x + self.p22 * v + self.g2 * command
        return x, v, (self.rate - v) * self.inv_dt
