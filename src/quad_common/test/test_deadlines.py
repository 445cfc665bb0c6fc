"""quad_common.deadlines: lateness against the real-time schedule (paced) or one period per tick (lockstep)."""

from __future__ import annotations

from quad_common.deadlines import DeadlineMonitor

MS = 1_000_000


def test_paced_ticks_are_late_against_their_due_time_and_catching_up_ends_it():
    monitor = DeadlineMonitor(2 * MS, 1 * MS, paced=True)
    assert monitor.tick(0, 100 * MS) == 0  # tick 0 sets t0
    assert not monitor.is_due(1, 101 * MS) and monitor.is_due(1, 102 * MS)
    assert monitor.tick(1, 102 * MS + 300_000) == 300_000  # within the threshold: no miss
    assert monitor.tick(2, 110 * MS) == 6 * MS  # a hiccup: due at 104 ms
    assert monitor.is_due(3, 110 * MS)  # behind: the plant runs the due ticks back to back
    assert monitor.tick(3, 110 * MS + 100_000) == 4 * MS + 100_000
    assert monitor.tick(4, 110 * MS + 200_000) == 2 * MS + 200_000
    assert monitor.tick(5, 110 * MS + 300_000) == 300_000
    assert monitor.tick(6, 110 * MS + 400_000) == 0  # early counts as on time
    stats = monitor.stats()
    assert stats == {"paced": True, "ticks": 6, "threshold_s": 0.001, "misses": 3, "max_lateness_s": 0.006,
                     "p99_lateness_s": 0.006}


def test_without_catch_up_a_skipped_period_moves_the_schedule_on():
    """rcl's timer keeps its phase and skips the periods it missed: the tick after a skip runs one period after
    the one it would have had, and is not late for it."""
    monitor = DeadlineMonitor(2 * MS, 1 * MS, paced=True, catch_up=False)
    monitor.tick(0, 100 * MS)
    assert monitor.tick(1, 102 * MS) == 0
    assert monitor.tick(2, 106 * MS + 600_000) == 2 * MS + 600_000  # due at 104 ms: one period skipped
    assert monitor.tick(3, 108 * MS + 100_000) == 100_000  # the timer's next call, 108 ms: on time
    assert monitor.tick(4, 110 * MS + 200_000) == 200_000
    assert monitor.tick(5, 119 * MS) == 7 * MS  # due at 112 ms: three more periods skipped
    assert monitor.tick(6, 120 * MS) == 0
    stats = monitor.stats()
    assert stats["misses"] == 2 and stats["skipped_periods"] == 4 and stats["max_lateness_s"] == 0.007
    # With catch-up the plant runs the due ticks itself: nothing is skipped and the schedule stays.
    caught = DeadlineMonitor(2 * MS, 1 * MS, paced=True)
    caught.tick(0, 100 * MS)
    caught.tick(1, 106 * MS)
    assert caught.tick(2, 106 * MS + 100_000) == 2 * MS + 100_000 and "skipped_periods" not in caught.stats()


def test_lockstep_lateness_is_the_round_trip_beyond_one_period():
    monitor = DeadlineMonitor(2 * MS, 1 * MS, paced=False)
    monitor.tick(0, 0)
    assert monitor.tick(1, 1 * MS) == 0  # faster than real time
    assert monitor.tick(2, 4 * MS) == 1 * MS  # 3 ms round trip: 1 ms over (not a miss: not beyond 1 ms)
    assert monitor.tick(3, 8 * MS) == 2 * MS  # no banking of the earlier fast tick
    assert monitor.stats()["misses"] == 1 and monitor.stats()["max_lateness_s"] == 0.002


def test_the_percentile_is_the_nearest_rank():
    monitor = DeadlineMonitor(1000, 10**9, paced=False)
    monitor.tick(0, 0)
    now = 0
    for k in range(1, 201):  # latenesses 1..200 ns, once each
        now += 1000 + k
        monitor.tick(k, now)
    assert monitor.percentile_ns(99.0) == 198 and monitor.percentile_ns(100.0) == 200
    assert DeadlineMonitor(1, 1, True).stats()["p99_lateness_s"] == 0
