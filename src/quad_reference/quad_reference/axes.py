"""The one interface every trajectory offers, and the per-axis pieces the trajectories are built from.

A trajectory is x_d, y_d, z_d, psi_d as pure functions of time (the quadrotor's flat outputs) with exact
derivatives. Every trajectory class of this package has

* ``evaluate(t) -> ReferenceSample``: position and yaw, their first and second derivatives (what the
  reference message carries and every law reads), and
* ``jerk(t) -> Jerk``: the third derivatives, for a law that wants them later (a flatness feed-forward
  of the body rates, say). The message does not carry them yet; docs/trajectories.md says how it would.

``t`` is a float (the fast path: the ``math`` module, what the reference node and the oracle call at
every tick) or a NumPy array of times (vectorised: the feasibility check, plots, tests).

Trajectories whose four axes are independent functions of time (every type but the paper's
prefiltered steps, which live in quad_reference.trajectory) are an :class:`AxesTrajectory` of four
axis functions: objects with ``values(t) -> (p, p', p'')`` and ``jerk(t) -> p'''``.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol

import numpy as np

from quad_common.frames import ReferenceSample

AXIS_NAMES = ("x", "y", "z", "psi")


class Jerk(NamedTuple):
    """The third derivatives of the reference [m/s^3, rad/s^3]."""

    x: float
    y: float
    z: float
    psi: float


class Trajectory(Protocol):
    def evaluate(self, t) -> ReferenceSample: ...

    def jerk(self, t) -> Jerk: ...


class AxisFunction(Protocol):
    def values(self, t) -> tuple: ...

    def jerk(self, t): ...


def sine_terms(amplitude: float, frequency: float, phase: float, t):
    """The terms of A sin(w t + phase) and its derivatives: (A sin, A w cos, A w^2 sin, A w^3 cos), so that
    p = A sin, p' = A w cos, p'' = -(A w^2 sin), p''' = -(A w^3 cos). Written in the order the paper
    scenario's sinusoids have always been evaluated (its results stay bit-identical)."""
    arg = frequency * t + phase
    if isinstance(arg, np.ndarray):
        sn, cs = np.sin(arg), np.cos(arg)
    else:
        sn, cs = math.sin(arg), math.cos(arg)
    return (amplitude * sn, amplitude * frequency * cs, amplitude * frequency * frequency * sn,
            amplitude * frequency * frequency * frequency * cs)


class SinusoidAxis:
    """offset + A sin(w t + phase) on one axis."""

    def __init__(self, offset: float = 0.0, amplitude: float = 0.0, frequency_rad_s: float = 0.0,
                 phase_rad: float = 0.0):
        values = (offset, amplitude, frequency_rad_s, phase_rad)
        if not all(math.isfinite(float(v)) for v in values):
            raise ValueError(f"a sinusoid's offset, amplitude, frequency and phase must be finite, got {values!r}")
        self.offset, self.amplitude, self.frequency, self.phase = (float(v) for v in values)

    def values(self, t):
        s, c1, s2, _ = sine_terms(self.amplitude, self.frequency, self.phase, t)
        return self.offset + s, c1, -s2

    def jerk(self, t):
        return -sine_terms(self.amplitude, self.frequency, self.phase, t)[3]


class AxesTrajectory:
    """A trajectory of four independent axis functions (x, y, z, psi)."""

    def __init__(self, x: AxisFunction, y: AxisFunction, z: AxisFunction, psi: AxisFunction):
        self.axes = (x, y, z, psi)

    def evaluate(self, t) -> ReferenceSample:
        (x, xd, xdd), (y, yd, ydd), (z, zd, zdd), (p, pd, pdd) = (a.values(t) for a in self.axes)
        return ReferenceSample(x, y, z, p, xd, yd, zd, pd, xdd, ydd, zdd, pdd)

    def jerk(self, t) -> Jerk:
        return Jerk(*(a.jerk(t) for a in self.axes))
