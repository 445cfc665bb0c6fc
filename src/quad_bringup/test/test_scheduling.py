"""quad_bringup.scheduling on real processes: a --priority run's threads at SCHED_FIFO once the plant ticks,
and quad run's backstop for a graph that cannot run (HangWatch)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_bringup.scheduling import HangWatch, main_thread_cpu_ticks, thread_stat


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


def _policies(pid: int) -> dict[str, set[str]]:
    """{thread name: its scheduling policies (proc(5) stat field 41)} of a process."""
    out: dict[str, set[str]] = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        stat = thread_stat(pid, tid)
        if stat is not None:
            out.setdefault(stat[0], set()).add(stat[1][41 - 3])
    return out


@pytest.mark.graph
def test_a_priority_run_moves_every_thread_but_the_asynchronous_sender_to_sched_fifo_once_it_ticks(tmp_path):
    import json

    if subprocess.run(["chrt", "-f", "10", "true"], capture_output=True).returncode != 0:
        pytest.skip("chrt -f is not allowed here (it needs root or CAP_SYS_NICE)")
    run = subprocess.Popen([sys.executable, "-m", "quad_cli.cli", "run", "--duration", "30", "--priority", "10",
                            "--runs-dir", str(tmp_path), "--run-id", "rt", "--quiet"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    run_dir = tmp_path / "rt"
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and run.poll() is None:
            log = run_dir / "logs" / "plant.log"
            if log.exists() and "started:" in log.read_text(errors="replace"):
                break
            time.sleep(0.05)
        assert run.poll() is None, run.communicate()[1][-500:]
        time.sleep(1.0)  # the launcher looks every 50 ms
        processes = json.loads((run_dir / "run.json").read_text())["processes"]
        seen = {name: _policies(pid) for name, pid in processes.items()}
    finally:
        run.send_signal(signal.SIGINT)
        try:
            run.wait(timeout=60)
        except subprocess.TimeoutExpired:
            run.kill()
            run.wait()
    for name, threads in seen.items():
        assert threads.pop("dds.asyn.0.0") == {"0"}, (name, threads)  # SCHED_OTHER
        assert all(policy == {"1"} for policy in threads.values()), (name, threads)  # SCHED_FIFO


def test_thread_stat_reads_a_thread_by_proc5_field_numbers():
    pid = os.getpid()
    name, fields = thread_stat(pid, pid)
    assert name == Path(f"/proc/{pid}/comm").read_text().strip()
    assert fields[3 - 3] in "RSDTtZI"  # field 3: the state
    assert int(fields[4 - 3]) == os.getppid()  # field 4: the parent
    assert thread_stat(pid, 2**22 + 1) is None  # no such thread
