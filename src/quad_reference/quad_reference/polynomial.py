"""Timed points interpolated by a minimum-snap or minimum-jerk spline (``trajectory.type: waypoints`` and
``csv``).

Given times t_0 < ... < t_n and, per axis, values y_0 .. y_n, the trajectory passes through every point at
its time and starts and ends at rest. Between t_0 and t_n each axis is the spline that minimises

    minimum_snap:  integral of (y'''')^2 dt   ->  degree 7, continuous to the 6th derivative at every point;
                   velocity, acceleration and jerk zero at t_0 and t_n (Mellinger & Kumar 2011)
    minimum_jerk:  integral of (y''')^2 dt    ->  degree 5, continuous to the 4th derivative at every point;
                   velocity and acceleration zero at t_0 and t_n

over every function through the points with those end conditions. With the times fixed and nothing but
the points constrained, the minimiser of the integral of the squared m-th derivative is the interpolating
spline of degree 2m - 1 with simple knots at the points (the classical variational property of splines;
de Boor, "A Practical Guide to Splines", ch. XIII), so no quadratic program is needed: SciPy's
``make_interp_spline`` computes it as a B-spline with the end derivatives as boundary conditions (one
banded solve for all four axes), and the test suite checks the result against the quadratic program
solved directly. Before t_0 the trajectory holds the first point and after t_n the last, at rest, which
the end conditions make continuous (to the jerk for minimum snap, to the acceleration for minimum jerk).

Why minimum snap for sparse waypoints: a quadrotor's body torques are a function of the snap of its
position (its attitude follows the acceleration, its angular acceleration the snap), so a minimum-snap
path asks the least of the inner loop between the points. Why minimum jerk for a CSV of dense samples: a
degree-5 spline through many close points oscillates less between them than a degree-7 one and is still
continuous to the 4th derivative, jerk included.

The B-spline is converted once to one polynomial per segment in local time (t - t_i), and evaluated with
Horner's rule on floats (the reference node and the oracle call it at every tick) or on arrays. SciPy is
used only to build the spline, never to evaluate it, so every process that builds it from the same points
evaluates the same coefficients with the same arithmetic (the graph stays bit-identical to the oracle).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from quad_reference.axes import AxesTrajectory

METHODS = {"minimum_snap": 4, "minimum_jerk": 3}  # method -> the derivative m whose square is minimised


def strictly_increasing_error(times) -> str | None:
    """Why a sequence of times cannot be the times of a trajectory's points (None if it can)."""
    if len(times) < 2:
        return f"needs at least 2 points, got {len(times)}"
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            return (f"times must be strictly increasing: point {i} at t = {times[i]!r} s does not come after "
                    f"point {i - 1} at t = {times[i - 1]!r} s")
    return None


class PiecewisePolynomial:
    """One axis: breakpoints b_0 < ... < b_m, segment i the polynomial sum_k c[i][k] (t - b_i)^k on
    [b_i, b_{i+1}); the value at b_0 before it and at b_m after it, with zero derivatives."""

    def __init__(self, breakpoints, coefficients):
        self.breakpoints = tuple(float(b) for b in breakpoints)
        coefficients = np.asarray(coefficients, dtype=float)
        if coefficients.ndim != 2 or coefficients.shape[0] != len(self.breakpoints) - 1:
            raise ValueError("need one row of coefficients per segment")
        degree = coefficients.shape[1] - 1
        # Per derivative order d = 0..3: the coefficients of the d-th derivative, lowest power first.
        self._coefficients = np.zeros((4, coefficients.shape[0], degree + 1))
        for d in range(4):
            for k in range(d, degree + 1):
                self._coefficients[d, :, k - d] = coefficients[:, k] * math.perm(k, d)
        self._rows = [[tuple(float(c) for c in row) for row in self._coefficients[d]] for d in range(4)]
        self._ends = (self._horner(0, 0, 0.0), self._horner(0, len(self._rows[0]) - 1,
                                                            self.breakpoints[-1] - self.breakpoints[-2]))

    def _horner(self, d: int, segment: int, tau: float) -> float:
        result = 0.0
        for c in reversed(self._rows[d][segment]):
            result = result * tau + c
        return result

    def _locate(self, t: float):
        """(segment, local time), or None outside [b_0, b_m] (then the trajectory holds its end)."""
        b = self.breakpoints
        if t < b[0] or t > b[-1]:
            return None
        i = min(bisect.bisect_right(b, t) - 1, len(b) - 2)
        return i, t - b[i]

    def values(self, t):
        if isinstance(t, np.ndarray):
            return tuple(self._array(d, t) for d in range(3))
        where = self._locate(t)
        if where is None:
            return self._ends[0 if t < self.breakpoints[0] else 1], 0.0, 0.0
        i, tau = where
        return self._horner(0, i, tau), self._horner(1, i, tau), self._horner(2, i, tau)

    def jerk(self, t):
        if isinstance(t, np.ndarray):
            return self._array(3, t)
        where = self._locate(t)
        return 0.0 if where is None else self._horner(3, *where)

    def _array(self, d: int, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        b = np.asarray(self.breakpoints)
        segment = np.clip(np.searchsorted(b, t, side="right") - 1, 0, len(b) - 2)
        tau = t - b[segment]
        rows = self._coefficients[d][segment]  # (len(t), degree + 1)
        result = np.zeros(t.shape)
        for k in range(rows.shape[-1] - 1, -1, -1):
            result = result * tau + rows[..., k]
        outside = (t < b[0]) | (t > b[-1])
        if d == 0:
            return np.where(t < b[0], self._ends[0], np.where(t > b[-1], self._ends[1], result))
        return np.where(outside, 0.0, result)


def fit_spline(times, values, method: str) -> list[PiecewisePolynomial]:
    """The minimum-snap or minimum-jerk spline (see the module docstring) through ``values`` (n points x
    axes) at ``times``, at rest at both ends: one PiecewisePolynomial per column."""
    from scipy.interpolate import BSpline, PPoly, make_interp_spline  # only when a spline is built

    if method not in METHODS:
        raise ValueError(f"unknown method {method!r} (known: {', '.join(METHODS)})")
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    problem = strictly_increasing_error(list(times))
    if problem is not None:
        raise ValueError(problem)
    if values.ndim != 2 or values.shape[0] != times.size or not np.all(np.isfinite(values)):
        raise ValueError("values must be finite, one row per time")
    m = METHODS[method]
    at_rest = [(order, np.zeros(values.shape[1])) for order in range(1, m)]  # derivatives 1 .. m-1 vanish at the ends
    spline = make_interp_spline(times, values, k=2 * m - 1, bc_type=(at_rest, at_rest))  # one banded solve
    out = []
    for axis in range(values.shape[1]):
        pieces = PPoly.from_spline(BSpline(spline.t, spline.c[:, axis], spline.k))
        breakpoints = pieces.x
        # from_spline repeats the end knots (empty segments): keep the segments inside [t_0, t_n].
        keep = np.flatnonzero((breakpoints[1:] > breakpoints[:-1]) & (breakpoints[:-1] >= times[0])
                              & (breakpoints[1:] <= times[-1]))
        bounds = np.append(breakpoints[keep], breakpoints[keep[-1] + 1])
        # PPoly: c[j, i] multiplies (t - x_i)^(degree - j); ours are lowest power first.
        out.append(PiecewisePolynomial(bounds, pieces.c[::-1, keep].T))
    return out


class TimedTrajectory(AxesTrajectory):
    """x, y, z, psi through timed points: ``points`` is n x 4 (x, y, z, psi) at ``times``."""

    def __init__(self, times, points, method: str = "minimum_snap"):
        self.times = tuple(float(t) for t in times)
        self.method = method
        super().__init__(*fit_spline(times, points, method))
