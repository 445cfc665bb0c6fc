"""Hover-thrust estimate for the altitude loop (not in the paper; docs/paper-notes.md A8).

The altitude law's output Vz is a vertical acceleration for the nominal vehicle: the mapping (eqs 9-11)
turns it into the vertical thrust m (Vz + g) with the nominal mass m. A vehicle of true mass m_true gets
the vertical specific force r (Vz + g), r = m / m_true, so a heavier or lighter vehicle than the
controllers assume (or a steady vertical force) is a constant acceleration error the law has to hold with
its robust terms alone; ADIFTSMC's Table 1 gains do that only with a steady error (0.108 m RMS at mass
x 1.3). PX4's hover thrust estimator learns the thrust that holds the vehicle and scales the thrust
command with it; this is that idea for this loop. Per outer tick k, with the vertical velocity v_k the
altitude law measures and c_{k-1} = Vz_{k-1} + g the specific force the inner loop delivered over the
last period (the output minus the allocation's unallocated part):

    a_k   = (v_k - v_{k-1}) / dt + g - b3 v_{k-1}          the measured specific force (eq 3, nominal drag)
    r_k   = clip(r_{k-1} + k (a_k / c_{k-1} - r_{k-1}), range),   k = 1 - exp(-dt / tau)
    Vz'_k = (Vz_k + g) / r_k - g                            what the mapping gets

so that the vehicle's vertical acceleration is the law's Vz again (r_k = r). The estimate is a
first-order low-pass (time constant tau) of the ratio of measured to commanded specific force, the
differences of the measured velocity telescoping under it (white velocity noise of std s moves r by
about k s / (dt c), 5e-4 for 5 mm/s at tau = 1 s). A velocity exactly equal to the previous one is a
stale sample (a real-time graph flying on late odometry), not a vehicle without acceleration: it does not
correct the estimate, and the next fresh sample's difference is taken over both periods. It absorbs
whatever acts like a thrust error: the mass mismatch and the slow part of a vertical disturbance.
``range`` bounds r (a mass between 1 / range[1] and 1 / range[0] of the nominal). tau = 0 turns the
estimate off: the law's Vz passes unchanged, bit for bit.

A restart (``restart``: on reset and on a bumpless switch) forgets the previous sample but keeps r, so the
first output after it uses the current estimate without a correction. Every value may be a float or an
array over batch members (``ops``).
"""

from __future__ import annotations

import math

from quad_common.mathops import SCALAR

# Below this fraction of g of delivered specific force a tick does not correct the estimate.
MIN_FORCE_FRACTION = 0.1


class HoverThrustEstimate:
    """r = m / m_true (vertical specific force delivered per unit commanded), and the scaling it implies."""

    def __init__(self, time_constant: float, ratio_range: tuple[float, float], gravity: float, b3: float,
                 ops=SCALAR):
        self.gravity, self.b3, self.ops = gravity, b3, ops
        self.ratio = 1.0
        self.configure(time_constant, ratio_range)
        self.restart()

    @property
    def active(self) -> bool:
        return self.time_constant > 0.0

    def configure(self, time_constant: float, ratio_range: tuple[float, float]) -> None:
        """New settings; the estimate is kept (clipped to the new range)."""
        self.time_constant = time_constant
        self.ratio_range = tuple(ratio_range)
        self.ratio = self.ops.clip(self.ratio, *self.ratio_range)

    def reset(self) -> None:
        self.ratio = 1.0
        self.restart()

    def restart(self) -> None:
        self._previous = None  # (velocity sample, output, time since that sample) of the last scaled tick
        self._delivered = None  # the inner loop's unallocated part of that output, if it reported one

    def delivered(self, excess) -> None:
        """The part of the last output the inner loop could not deliver (output - delivered)."""
        self._delivered = excess

    def scale(self, vz, velocity, dt):
        """Correct the estimate with ``velocity`` (v_k) and return the scaled Vz'_k for the law's ``vz``."""
        if not self.active:
            return vz
        ops, g = self.ops, self.gravity
        kept_velocity, elapsed = velocity, 0.0
        if self._previous is not None:
            previous_velocity, previous_output, previous_elapsed = self._previous
            unallocated = 0.0 if self._delivered is None else self._delivered
            force = previous_output - unallocated + g  # c_{k-1} >= 0 (the allocation only cuts thrust)
            span = previous_elapsed + dt  # since the sample the difference is taken from
            measured = (velocity - previous_velocity) / span + g - self.b3 * previous_velocity
            gain = 1.0 - math.exp(-dt / self.time_constant)
            # Near zero delivered thrust the ratio says nothing (and would divide by ~0): keep the estimate.
            # The very same velocity again is a stale sample (a real-time graph's late odometry), not a
            # vehicle without acceleration: it corrects nothing, and the next difference spans both ticks.
            fresh = velocity != previous_velocity
            informative = fresh & (force > MIN_FORCE_FRACTION * g)
            ratio = self.ratio + gain * (measured / ops.where(informative, force, g) - self.ratio)
            ratio = ops.where(informative & ops.isfinite(ratio), ratio, self.ratio)
            self.ratio = ops.clip(ratio, *self.ratio_range)
            kept_velocity = ops.where(fresh, velocity, previous_velocity)
            elapsed = ops.where(fresh, 0.0, span)
        output = (vz + g) / self.ratio - g
        self._previous = (kept_velocity, output, elapsed)
        self._delivered = None
        return output

    def unscale(self, output):
        """The law's Vz whose scaled value is ``output`` (the inverse of ``scale`` at the current estimate)."""
        if not self.active:
            return output
        return self.ratio * (output + self.gravity) - self.gravity
