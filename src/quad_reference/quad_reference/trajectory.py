"""The paper's reference: prefiltered steps plus a sinusoid per axis (``trajectory.type: steps_sine``).

x_d, y_d, z_d, psi_d with exact first, second and third derivatives, as a pure function of time.

Each axis a in (x, y, z, psi) is

    a_d(t) = F[steps_a](t) + A_a sin(w_a t + phase_a)

where steps_a is piecewise constant (value ``step_values[i]`` for t >= ``step_times[i]``, ``initial``
before the first step time) and F is a critically damped second-order prefilter

    r'' = w^2 (steps - r) - 2 w r',   at rest at ``initial`` before the first step time.

The filter's response is the exact superposition of its unit step response
s(tau) = 1 - (1 + w tau) e^{-w tau},  s'(tau) = w^2 tau e^{-w tau},  s''(tau) = w^2 e^{-w tau} (1 - w tau):

    F(t) = initial + sum_{i: t >= t_i} (v_i - v_{i-1}) s(t - t_i),    v_{-1} = initial

so position, velocity, acceleration and jerk are exact at any t with no integration state (the reference node
can evaluate psi_d at every inner tick, any node can evaluate it at any time, and a replay reproduces it).
F and F' are continuous; F'' jumps by w^2 (v_i - v_{i-1}) at a step, and the jerk
s'''(tau) = -w^3 e^{-w tau} (2 - w tau) by -2 w^3 (v_i - v_{i-1}).

Why a prefilter (not in the paper): fed raw, the paper's x and y steps demand Vx(0) of about 129 m/s^2
(65 degrees of tilt) and the cascade diverges within 0.1 s (implementation notes, section 8). The notes
used w = 2 rad/s.

Paper scenario (Section IV): x_d = 1 (0 <= t <= 4), 0.8 (4 < t <= 8), 0.4 (8 < t <= 15);
y_d = 0.8 (t <= 8), 0.3 (t > 8); z_d = sin t; psi_d = sin(0.8 t). Steps here take their new value AT the
step time (t >= t_i), the paper's intervals at the instant after; the two differ only at the two instants
t = 4 and t = 8 and not at all after the prefilter, which is continuous.

The reference is the same for every member of a batch: evaluate it once per time and broadcast.
``evaluate``, ``jerk`` and ``raw`` take a float (the fast path, with the math module) or a NumPy array of
times (vectorised, for plots, the feasibility check and tests). The other trajectory types share this
interface (quad_reference.axes).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from quad_common.frames import ReferenceSample  # shared with the message conversions
from quad_reference.axes import AXIS_NAMES, Jerk, sine_terms

__all__ = ["AXIS_NAMES", "AxisReference", "Jerk", "PAPER_AXES", "ReferenceSample", "ReferenceTrajectory"]


@dataclass(frozen=True)
class AxisReference:
    """One axis: prefiltered steps plus a sinusoid."""

    step_times: tuple[float, ...] = (0.0,)
    step_values: tuple[float, ...] = (0.0,)
    initial: float = 0.0
    sine_amplitude: float = 0.0
    sine_frequency_rad_s: float = 0.0
    sine_phase_rad: float = 0.0

    def __post_init__(self):
        times = tuple(float(v) for v in self.step_times)
        values = tuple(float(v) for v in self.step_values)
        object.__setattr__(self, "step_times", times)
        object.__setattr__(self, "step_values", values)
        if not times:
            raise ValueError("step_times must have at least one entry")
        if len(times) != len(values):
            raise ValueError(f"step_times and step_values must have the same length ({len(times)} != {len(values)})")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError(f"step_times must be strictly increasing, got {times!r}")
        if not all(math.isfinite(v) for v in times + values):
            raise ValueError("step times and values must be finite")

    def raw_steps(self, t: float) -> float:
        """The unfiltered step value at time t: values[i] for t >= times[i], ``initial`` before times[0]."""
        i = bisect.bisect_right(self.step_times, t)
        return self.initial if i == 0 else self.step_values[i - 1]


PAPER_AXES = {
    "x": AxisReference(step_times=(0.0, 4.0, 8.0), step_values=(1.0, 0.8, 0.4)),
    "y": AxisReference(step_times=(0.0, 8.0), step_values=(0.8, 0.3)),
    "z": AxisReference(sine_amplitude=1.0, sine_frequency_rad_s=1.0),
    "psi": AxisReference(sine_amplitude=1.0, sine_frequency_rad_s=0.8),
}


class ReferenceTrajectory:
    """x_d, y_d, z_d, psi_d and their first two derivatives at any time (see the module docstring)."""

    def __init__(self, x: AxisReference = AxisReference(), y: AxisReference = AxisReference(),
                 z: AxisReference = AxisReference(), psi: AxisReference = AxisReference(),
                 natural_frequency_rad_s: float = 2.0):
        """Axes not given are constant 0; :meth:`paper` builds the paper's scenario."""
        if not (natural_frequency_rad_s > 0.0 and math.isfinite(natural_frequency_rad_s)):
            raise ValueError(f"natural_frequency_rad_s must be > 0, got {natural_frequency_rad_s!r}")
        self.axes = (x, y, z, psi)
        self.natural_frequency_rad_s = w = float(natural_frequency_rad_s)
        self._w2 = w * w
        # Per axis: (initial, ((t_i, jump_i), ...) without zero jumps, A, w_s, phase).
        self._plan = []
        for ax in self.axes:
            jumps, prev = [], ax.initial
            for ti, vi in zip(ax.step_times, ax.step_values):
                if vi != prev:
                    jumps.append((ti, vi - prev))
                prev = vi
            self._plan.append((float(ax.initial), tuple(jumps), float(ax.sine_amplitude),
                               float(ax.sine_frequency_rad_s), float(ax.sine_phase_rad)))

    @classmethod
    def paper(cls, natural_frequency_rad_s: float = 2.0) -> ReferenceTrajectory:
        """Section IV's x_d, y_d, z_d = sin t, psi_d = sin 0.8 t, steps prefiltered at w (notes: 2 rad/s)."""
        return cls(**PAPER_AXES, natural_frequency_rad_s=natural_frequency_rad_s)

    # Scalar fast path ---------------------------------------------------------------------------------

    def _axis(self, plan, t):
        initial, jumps, amp, ws, ph = plan
        pos, vel, acc = initial, 0.0, 0.0
        w, w2 = self.natural_frequency_rad_s, self._w2
        exp = math.exp
        for ti, d in jumps:
            tau = t - ti
            if tau < 0.0:
                break
            wt = w * tau
            e = exp(-wt)  # underflows to 0.0 (no error) long after the step
            pos += d * (1.0 - (1.0 + wt) * e)
            vel += d * w2 * tau * e
            acc += d * w2 * e * (1.0 - wt)
        if amp != 0.0:
            s, c1, s2, _ = sine_terms(amp, ws, ph, t)
            pos += s
            vel += c1
            acc -= s2
        return pos, vel, acc

    def _axis_jerk(self, plan, t):
        _, jumps, amp, ws, ph = plan
        w = self.natural_frequency_rad_s
        w3 = w * self._w2
        jerk = 0.0
        for ti, d in jumps:
            tau = t - ti
            if tau < 0.0:
                break
            wt = w * tau
            jerk -= d * w3 * math.exp(-wt) * (2.0 - wt)
        if amp != 0.0:
            jerk -= sine_terms(amp, ws, ph, t)[3]
        return jerk

    def evaluate(self, t) -> ReferenceSample:
        """The filtered reference at time ``t`` (a float, or an array of times)."""
        if isinstance(t, np.ndarray):
            return self._evaluate_array(t)
        t = float(t)
        (x, xd, xdd), (y, yd, ydd), (z, zd, zdd), (p, pd, pdd) = (self._axis(plan, t) for plan in self._plan)
        return ReferenceSample(x, y, z, p, xd, yd, zd, pd, xdd, ydd, zdd, pdd)

    def jerk(self, t) -> Jerk:
        """The third derivatives of the filtered reference at ``t`` (a float, or an array of times)."""
        if isinstance(t, np.ndarray):
            return self._jerk_array(t)
        t = float(t)
        return Jerk(*(self._axis_jerk(plan, t) for plan in self._plan))

    def raw(self, t) -> ReferenceSample:
        """The unfiltered reference (the paper's printed signals, for plots): raw steps plus the sinusoid.

        The derivatives are the sinusoid's (the steps' are zero except at the step instants)."""
        if isinstance(t, np.ndarray):
            return self._raw_array(t)
        t = float(t)
        out = []
        for ax, (_, _, amp, ws, ph) in zip(self.axes, self._plan):
            sine, rate, curvature, _ = sine_terms(amp, ws, ph, t)
            out.append((ax.raw_steps(t) + sine, rate, -curvature))
        return ReferenceSample(*(v[0] for v in out), *(v[1] for v in out), *(v[2] for v in out))

    # Vectorised path (arrays of times) ---------------------------------------------------------------

    def _evaluate_array(self, t: np.ndarray) -> ReferenceSample:
        t = np.asarray(t, dtype=float)
        w, w2 = self.natural_frequency_rad_s, self._w2
        out = []
        for initial, jumps, amp, ws, ph in self._plan:
            pos, vel, acc = np.full(t.shape, initial), np.zeros(t.shape), np.zeros(t.shape)
            for ti, d in jumps:
                tau = np.maximum(t - ti, 0.0)
                on = t >= ti
                wt = w * tau
                e = np.exp(-wt)
                pos += np.where(on, d * (1.0 - (1.0 + wt) * e), 0.0)
                vel += np.where(on, d * w2 * tau * e, 0.0)
                acc += np.where(on, d * w2 * e * (1.0 - wt), 0.0)
            s, c1, s2, _ = sine_terms(amp, ws, ph, t)
            pos += s
            vel += c1
            acc -= s2
            out.append((pos, vel, acc))
        return ReferenceSample(*(v[0] for v in out), *(v[1] for v in out), *(v[2] for v in out))

    def _jerk_array(self, t: np.ndarray) -> Jerk:
        t = np.asarray(t, dtype=float)
        w = self.natural_frequency_rad_s
        w3 = w * self._w2
        out = []
        for _, jumps, amp, ws, ph in self._plan:
            jerk = -sine_terms(amp, ws, ph, t)[3]
            for ti, d in jumps:
                wt = w * np.maximum(t - ti, 0.0)
                jerk = jerk - np.where(t >= ti, d * w3 * np.exp(-wt) * (2.0 - wt), 0.0)
            out.append(jerk)
        return Jerk(*out)

    def _raw_array(self, t: np.ndarray) -> ReferenceSample:
        t = np.asarray(t, dtype=float)
        out = []
        for ax, (_, _, amp, ws, ph) in zip(self.axes, self._plan):
            values = np.array((ax.initial,) + ax.step_values)
            steps = values[np.searchsorted(np.array(ax.step_times), t, side="right")]
            sine, rate, curvature, _ = sine_terms(amp, ws, ph, t)
            out.append((steps + sine, rate, -curvature))
        return ReferenceSample(*(v[0] for v in out), *(v[1] for v in out), *(v[2] for v in out))
