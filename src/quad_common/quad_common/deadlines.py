"""Deadline misses of the plant's ticks: how late each tick ran against the wall clock (pure; no rclpy).

The plant knows when each tick should have happened in real time:

* **real time** (``paced``): tick k is due at ``t0 + k * period``, t0 the wall time of tick 0. Its
  lateness is how much later the plant published it. With ``catch_up`` (graph.realtime_catch_up) the plant
  runs the ticks that are due back to back after a late one (the vehicle's world does not pause), so one
  hiccup makes the ticks until it caught up late, not every tick after it. Without it the plant's timer
  skips the periods it missed (rcl's timers keep their phase), so a tick later than a whole period moves
  the schedule on by the periods skipped (``skipped_periods``; the world paused that long). Measured
  against the unmoved schedule every tick after a skip read as late: 5000 misses of 5000 ticks in a 20 s
  real-time fault run; 13 of 3000 with 2 skipped periods in a 12 s run of the same fault since;
* **lockstep**: nothing is due on the wall clock; a tick's lateness is how much longer its round trip
  (state out, command back, integration) took than one period, i.e. by how much it would have missed its
  deadline had the graph been paced. A lockstep run faster than real time on average can still miss.

A tick later than ``threshold_ns`` is a **miss**. The statistics (count, worst and 99th-percentile
lateness) cover every tick after tick 0; the latenesses are kept (8 bytes a tick) so the percentile is
exact.
"""

from __future__ import annotations

import math
from array import array


class DeadlineMonitor:
    def __init__(self, period_ns: int, threshold_ns: int, paced: bool, catch_up: bool = True):
        self.period_ns = int(period_ns)
        self.threshold_ns = int(threshold_ns)
        self.paced = paced
        self.catch_up = catch_up
        self.skipped_periods = 0
        self.start_ns: int | None = None
        self._previous_ns: int | None = None
        self.misses = 0
        self.max_ns = 0
        self._lateness = array("q")

    def due_ns(self, tick: int) -> int:
        """Wall time (monotonic ns) tick ``tick`` is due at in real time."""
        return self.start_ns + tick * self.period_ns

    def is_due(self, tick: int, now_ns: int) -> bool:
        """Real time: whether ``tick`` is due already (the plant is behind and catches up)."""
        return self.start_ns is not None and now_ns >= self.due_ns(tick)

    def tick(self, tick: int, now_ns: int) -> int:
        """Tick ``tick`` ran at ``now_ns``; its lateness [ns] (0 for tick 0, which sets t0)."""
        if self.start_ns is None:
            self.start_ns = self._previous_ns = now_ns - tick * self.period_ns
            return 0
        if self.paced:
            late = now_ns - self.due_ns(tick)
            if not self.catch_up and late >= self.period_ns:
                skipped = late // self.period_ns  # the timer's next call is a period after the latest it missed
                self.skipped_periods += skipped
                self.start_ns += skipped * self.period_ns
        else:
            late = now_ns - self._previous_ns - self.period_ns
        self._previous_ns = now_ns
        late = max(late, 0)
        self._lateness.append(late)
        if late > self.threshold_ns:
            self.misses += 1
        if late > self.max_ns:
            self.max_ns = late
        return late

    def percentile_ns(self, q: float) -> int:
        """The q-th percentile (nearest rank) of the latenesses so far; 0 without any."""
        if not self._lateness:
            return 0
        ordered = sorted(self._lateness)
        return ordered[min(len(ordered) - 1, max(0, math.ceil(q / 100.0 * len(ordered)) - 1))]

    def stats(self) -> dict:
        """For the plant's summary and /diagnostics (seconds, rounded to the microsecond)."""
        return {"paced": self.paced, "ticks": len(self._lateness), "threshold_s": self.threshold_ns * 1e-9,
                "misses": self.misses, "max_lateness_s": round(self.max_ns * 1e-9, 6),
                "p99_lateness_s": round(self.percentile_ns(99.0) * 1e-9, 6),
                **({"skipped_periods": self.skipped_periods} if self.paced and not self.catch_up else {})}
