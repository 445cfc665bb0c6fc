"""ProcessGroup: whole process groups are stopped and reaped, crashes are reported, nothing is left."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from quad_bringup.launcher import ProcessGroup

# Shell one-liners start fast (the venv's python re-executes itself once, which costs time).
IGNORE_SIGNALS = "trap '' INT TERM"


def _alive(pid: int) -> bool:
    """Running, i.e. existing and not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_bytes()
    except FileNotFoundError:
        return False
    return stat[stat.rfind(b")") + 2:].split()[0] != b"Z"


def _wait_for_pids(path: Path, n: int, timeout: float = 5.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            pids = [int(x) for x in path.read_text().split()]
            if len(pids) >= n:
                return pids
        time.sleep(0.01)
    raise TimeoutError(f"{path}: fewer than {n} pids")


def test_stop_interrupts_then_escalates_and_kills_grandchildren(tmp_path):
    with ProcessGroup(tmp_path / "logs") as group:
        # A polite child whose grandchildren are one polite and one that ignores SIGINT/SIGTERM.
        group.start("polite", ["sh", "-c", f"sleep 300 & echo $! >> {tmp_path}/a; "
                                           f"({IGNORE_SIGNALS}; exec sleep 300) & echo $! >> {tmp_path}/a; "
                                           f"echo $$ >> {tmp_path}/a; wait"])
        # A child that ignores both (so do its grandchildren: ignored signals survive exec).
        group.start("stubborn", ["sh", "-c", f"{IGNORE_SIGNALS}; sleep 300 & echo $! >> {tmp_path}/b; "
                                             f"echo $$ >> {tmp_path}/b; wait"])
        pids = _wait_for_pids(tmp_path / "a", 3) + _wait_for_pids(tmp_path / "b", 2)
        assert all(_alive(p) for p in pids)
        assert group.poll() == []
        assert sorted(group.running()) == ["polite", "stubborn"]

        t0 = time.monotonic()
        codes = group.stop(grace_s=0.5, term_s=0.3)
        elapsed = time.monotonic() - t0
    assert not any(_alive(p) for p in pids)
    assert codes["stubborn"] == -signal.SIGKILL
    assert codes["polite"] is not None
    assert elapsed < 3.0  # 0.5 + 0.3 + the kill, not the 300 s of the sleepers
    assert group.stop() == codes  # idempotent


def test_crashing_child_is_reported_with_name_code_and_log(tmp_path):
    with ProcessGroup(tmp_path) as group:
        group.start("sleeper", ["sleep", "300"])
        group.start("crasher", ["sh", "-c", "echo starting; echo 'boom: bad gain' >&2; exit 7"])
        deadline = time.monotonic() + 5
        while not group.poll() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert group.poll() == [("crasher", 7)]
        assert group.running() == ["sleeper"]
        assert group.tail("crasher", 1) == "boom: bad gain"  # stderr goes to the same log
        assert group.tail("crasher") == "starting\nboom: bad gain"
        assert "crasher exited with 7" in group.describe_failures()
        with pytest.raises(TimeoutError, match="sleeper"):
            group.wait_all(timeout=0.2)
    assert dict(group.poll())["sleeper"] == -signal.SIGINT


def test_orphaned_grandchild_is_still_killed(tmp_path):
    with ProcessGroup(tmp_path) as group:
        # The child exits at once; its grandchild (ignoring INT and TERM) stays in the group.
        group.start("orphaner", ["sh", "-c", f"({IGNORE_SIGNALS}; exec sleep 300) & "
                                             f"echo $! > {tmp_path}/g; exit 3"])
        (grandchild,) = _wait_for_pids(tmp_path / "g", 1)
        assert group.wait("orphaner", timeout=5) == 3
        assert _alive(grandchild)
        group.stop(grace_s=0.2, term_s=0.2)
        assert not _alive(grandchild)


def test_context_manager_stops_on_exception(tmp_path):
    with pytest.raises(RuntimeError, match="bring-up failed"):
        with ProcessGroup(tmp_path) as group:
            pid = group.start("sleeper", ["sleep", "300"]).pid
            raise RuntimeError("bring-up failed")
    assert not _alive(pid)
    assert group.returncode("sleeper") == -signal.SIGINT


def test_environment_overlay_and_unset(tmp_path, monkeypatch):
    monkeypatch.setenv("QUAD_TEST_B", "inherited")
    monkeypatch.setenv("QUAD_TEST_C", "kept")
    with ProcessGroup(tmp_path) as group:
        group.start("env", ["sh", "-c", 'echo "$QUAD_TEST_A ${QUAD_TEST_B-unset} $QUAD_TEST_C"'],
                    env={"QUAD_TEST_A": "set", "QUAD_TEST_B": None})
        assert group.wait("env", timeout=5) == 0
        assert group.tail("env") == "set unset kept"
        with pytest.raises(ValueError, match="already"):
            group.start("env", ["true"])


_SUPERVISOR = textwrap.dedent("""
    import sys, time
    from quad_bringup.launcher import ProcessGroup

    with ProcessGroup(sys.argv[1], stop_grace_s=0.5) as group:
        child = group.start("worker", ["sh", "-c", sys.argv[2]])
        print(child.pid, flush=True)
        time.sleep(60)
""")


def _start_supervisor(tmp_path, command: str) -> tuple[subprocess.Popen, int]:
    sup = subprocess.Popen([sys.executable, "-c", _SUPERVISOR, str(tmp_path), command],
                           stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    return sup, int(sup.stdout.readline())


def _wait_dead(pids: list[int], timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.02)
    return not any(_alive(p) for p in pids)


def test_sigterm_to_the_supervisor_stops_the_whole_group(tmp_path):
    sup, child = _start_supervisor(tmp_path, "sleep 300 & echo $!; wait")
    try:
        (grandchild,) = _wait_for_pids(tmp_path / "worker.log", 1)
        sup.send_signal(signal.SIGTERM)
        assert sup.wait(10) == 128 + signal.SIGTERM  # SystemExit unwound the with block
        # Within the stop: sh's background sleep ignores SIGINT (POSIX, for asynchronous commands of
        # a non-interactive shell), so it takes the 0.5 s grace and a SIGTERM.
        assert _wait_dead([child, grandchild], timeout=1.0)
    finally:
        sup.kill()
        sup.wait()
        sup.stdout.close()


def test_sigkilled_supervisor_still_terminates_its_children(tmp_path):
    # The one exit no handler sees: PR_SET_PDEATHSIG makes the kernel send the child SIGTERM.
    # (Only the direct child: a grandchild of a child that does not pass it on would survive; the
    # graph's processes are single rclpy processes, so this is the case that matters.)
    sup, child = _start_supervisor(tmp_path, "exec sleep 300")
    try:
        time.sleep(0.1)
        assert _alive(child)
        sup.send_signal(signal.SIGKILL)
        sup.wait(10)
        assert _wait_dead([child], timeout=5.0)
    finally:
        sup.stdout.close()
        if _alive(child):
            os.kill(child, signal.SIGKILL)
