"""quad run's backstop for a graph that cannot run (graph_run.HangWatch), on real processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from quad_bringup.graph_run import HangWatch, main_thread_cpu_ticks


def _child(code: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-S", "-c", code])


def test_a_plant_that_never_starts_ticking_is_given_up_after_the_start_limit():
    watch = HangWatch(os.getpid(), start_limit_s=0.2, silence_limit_s=60.0)
    assert watch.check(time.monotonic(), ticking=False) is None
    time.sleep(0.3)
    assert "did not start ticking" in watch.check(time.monotonic(), ticking=False)


def test_a_stopped_plant_is_given_up_and_a_running_one_is_not():
    busy, stopped = _child("while True: pass"), _child("import time; time.sleep(60)")
    try:
        os.kill(stopped.pid, signal.SIGSTOP)
        watches = {"busy": HangWatch(busy.pid, 0.0, 0.5), "stopped": HangWatch(stopped.pid, 0.0, 0.5)}
        answers = {name: [] for name in watches}
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            for name, watch in watches.items():
                answers[name].append(watch.check(time.monotonic(), ticking=True))
            time.sleep(0.05)
        assert not any(answers["busy"]), answers["busy"]
        assert "got no CPU time" in (answers["stopped"][-1] or ""), answers["stopped"][-3:]
    finally:
        for child in (busy, stopped):
            child.kill()
            child.wait()


def test_a_gone_process_is_no_hang():
    child = _child("pass")
    child.wait()
    assert main_thread_cpu_ticks(child.pid) is None
    watch = HangWatch(child.pid, 0.0, 0.0)
    assert watch.check(time.monotonic(), ticking=True) is None
    assert watch.check(time.monotonic() + 5, ticking=True) is None
