"""Second-order command filter: the derivatives of phi_d and theta_d that the attitude law needs.

The paper uses eta_d' and eta_d'' in (45) but never says how they are made for the computed angles
phi_d, theta_d. Each angle passes through x'' = w_n^2 (u - x) - 2 zeta w_n x', discretised exactly for a
zero-order-hold input (the matrix exponential, computed once), so the filter is exact at any rate.
At tick k the filter advances one step with u_k held and outputs the state (x, x') at t_k and the mean
acceleration over [t_k, t_k+1], (x'_{k+1} - x'_k) / dt: the feedforward that matches the interval over
which the attitude command is held (the instantaneous x'' jumps by w_n^2 du at every input step).
The first input initialises the filter at rest on that value (bumpless start).
Default w_n = 40 rad/s, zeta = 0.9 (notes: w_n = 20 diverged in closed loop).

Acceleration bound (``authority_share``, not in the paper; docs/paper-notes.md T17). ``update(command,
limit)`` keeps the mean acceleration within +-limit [rad/s^2], the angular acceleration the inner loop
finds the rotors can give (quad_attitude_ctrl.inner_loop). The linear filter is
x'' = 2 zeta w_n (v*(u - x) - x') with the rate v*(e) = w_n / (2 zeta) e; bounded, the rate it approaches is
that of quad_common.axis_laws.approach_speed with the limit as deceleration (the linear rate within
|e| <= limit (2 zeta / w_n)^2, beyond it the speed from which the limit stops at u: no overshoot), and the
acceleration is clipped to the limit and held over the tick (x, x' integrated exactly for it). Where the
linear step's acceleration is within the limit and the error within the linear region, the exact ZOH step
is taken unchanged, so a filter the limit never reaches is the linear one, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_common.axis_laws import approach_speed
from quad_common.mathops import SCALAR


@dataclass(frozen=True)
class CommandFilterGains:
    natural_frequency: float = 40.0  # w_n [rad/s]
    damping: float = 0.9  # zeta
    # The share of the roll / pitch authority the filters' accelerations may use (the inner loop's bound,
    # T17); 0 = unbounded, the linear filter.
    authority_share: float = 1.0

    def __post_init__(self):
        if self.natural_frequency <= 0.0 or self.damping <= 0.0:
            raise ValueError("command filter needs positive natural frequency and damping")
        if not 0.0 <= self.authority_share <= 1.0:
            raise ValueError(f"authority_share must lie in [0, 1], got {self.authority_share!r}")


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

    def __init__(self, gains: CommandFilterGains, dt: float, ops=SCALAR):
        w, z = gains.natural_frequency, gains.damping
        self.ops = ops
        self.dt = dt
        self.speed_gain = w / (2.0 * z)
        self.rate_gain = 2.0 * z * w
        self.inv_dt = 1.0 / dt
        phi, gamma = zoh_discretize(np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]]), np.array([0.0, w * w]), dt)
        # Plain floats: the update runs every tick on the scalar path.
        (self.p11, self.p12), (self.p21, self.p22) = phi.tolist()
        self.g1, self.g2 = gamma.tolist()
        self.reset()

    def reset(self) -> None:
        self.value = None
        self.rate = 0.0

    def update(self, command, limit=None):
        """Return (value, rate, mean acceleration) at this tick, advancing one step with ``command`` held;
        ``limit`` [rad/s^2] (a float, or an array with ``ops=ARRAY``) bounds the acceleration (module
        docstring), None leaves the filter linear."""
        if self.value is None:
            self.value, self.rate = command, 0.0 * command
        x, v = self.value, self.rate
        value = self.p11 * x + self.p12 * v + self.g1 * command
        rate = self.p21 * x + self.p22 * v + self.g2 * command
        if limit is not None:
            ops, dt = self.ops, self.dt
            error = command - x
            desired = approach_speed(ops, error, self.speed_gain, limit)  # the rate x' should approach
            shaped = ops.clip(self.rate_gain * (desired - v), -limit, limit)
            linear = (rate - v) * self.inv_dt
            bounded = (abs(linear) > limit) | (abs(error) > limit / (self.speed_gain * self.speed_gain))
            value = ops.where(bounded, x + dt * v + 0.5 * dt * dt * shaped, value)
            rate = ops.where(bounded, v + dt * shaped, rate)
        self.value, self.rate = value, rate
        return x, v, (rate - v) * self.inv_dt
