"""quad_common.node_runner.StopSignals without ROS: stop requests from SIGINT/SIGTERM, with signals that
come together counted as one."""

from __future__ import annotations

import signal

from quad_common.node_runner import SIGNALS_TOGETHER_S, StopSignals


def _signals():
    now = [10.0]
    return StopSignals(clock=lambda: now[0]), now


def test_no_signal_no_request():
    stop, _ = _signals()
    assert stop.count == 0 and stop.reason is None


def test_a_later_second_signal_is_a_second_request():
    stop, now = _signals()
    stop(signal.SIGINT, None)
    assert stop.count == 1 and stop.reason == "SIGINT"
    now[0] += SIGNALS_TOGETHER_S
    stop(signal.SIGTERM, None)
    assert stop.count == 2 and stop.reason == "SIGINT"  # the reason stays the first one's


def test_signals_that_come_together_are_one_request():
    """What a stopped process gets when it resumes: quad run's SIGINT and its later SIGTERM at once."""
    stop, now = _signals()
    stop(signal.SIGINT, None)
    now[0] += SIGNALS_TOGETHER_S * 0.01
    stop(signal.SIGTERM, None)
    assert stop.count == 1 and stop.reason == "SIGINT"
    now[0] += SIGNALS_TOGETHER_S
    stop(signal.SIGINT, None)  # and a signal after them still asks to stop at once
    assert stop.count == 2
