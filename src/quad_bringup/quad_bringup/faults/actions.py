"""What a fault does to a running graph: signals, stops, files taken away, tools started against it."""

from __future__ import annotations

import contextlib
import json
import os
import resource
import shutil
import signal
import subprocess
import time

from quad_bringup.faults.base import FaultRun, quad_argv
from quad_recording.run_files import read_json


def _problem(run: FaultRun, text: str) -> None:
    run.extra.setdefault("problems", []).append(text)


def kill(process: str, sig: int = signal.SIGKILL):
    def action(run: FaultRun) -> None:
        os.kill(run.processes[process], sig)
    return action


def pause(process: str, seconds: float):
    """SIGSTOP the process (a hang), and SIGCONT it ``seconds`` later."""
    def action(run: FaultRun) -> None:
        pid = run.processes[process]
        os.kill(pid, signal.SIGSTOP)
        time.sleep(seconds)
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGCONT)
    return action


def freeze_all_but(spared: str):
    """SIGSTOP every process of the run but ``spared``, for good: nothing of the graph can run, so no node's
    deadline can fire (what a real-time livelock does to it); only quad run's own backstop can end the run."""
    def action(run: FaultRun) -> None:
        for name, pid in run.processes.items():
            if name != spared:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGSTOP)
    return action


def starve_while_dead(dead: str, starved: str, after_s: float, for_s: float):
    """SIGKILL ``dead``; ``after_s`` later, once the lockstep graph stopped on it, stop ``starved`` (a node
    downstream that now waits) for ``for_s``: long enough that it resumes after the plant's deadline but
    before the failsafe's end, where the plant names its suspect from the stall reports."""
    def action(run: FaultRun) -> None:
        os.kill(run.processes[dead], signal.SIGKILL)
        time.sleep(after_s)
        pause(starved, for_s)(run)
    return action


def signal_launcher(sig: int):
    def action(run: FaultRun) -> None:
        run.proc.send_signal(sig)
    return action


def quiesce_then_kill_recorder(run: FaultRun) -> None:
    """SIGSTOP the plant (the lockstep graph falls quiet), wait until the recorder has flushed what the others
    still published, then SIGKILL the recorder: what it loses can be told apart from what was published after
    its death.

    Quiet is the bag's file unchanged for two flush periods (at least 1.5 s after the stop, at most 10 s): a
    fixed 1.5 s was not enough on a loaded machine, where the reference node, starved for 0.98 s, published its
    last message of the stopped tick late and the recorder's next flush had not come before the kill (one
    /quad/reference and one /quad/cmd/accel_z lost with three suite jobs on two cores, measured)."""
    from quad_recording.recorder_node import DEFAULT_FLUSH_PERIOD_S  # fault runs keep the default

    os.kill(run.processes["plant"], signal.SIGSTOP)
    mcap = _bag_file(run)
    stopped = time.monotonic()
    size, changed = _size(mcap), stopped
    while time.monotonic() - stopped < 10.0:
        time.sleep(0.1)
        now, current = time.monotonic(), _size(mcap)
        if current != size:
            size, changed = current, now
        elif now - stopped >= 1.5 and now - changed >= 2 * DEFAULT_FLUSH_PERIOD_S:
            break
    else:
        _problem(run, f"the bag still grew 10 s after the plant stopped (last at {changed - stopped:.1f} s)")
    os.kill(run.processes["recorder"], signal.SIGKILL)


def _bag_file(run: FaultRun):
    """The MCAP file the run's recorder writes."""
    return run.run_dir / "bag" / "bag.mcap"


def _size(path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return -1


def cap_recorder_file_size(run: FaultRun) -> None:
    mcap = _bag_file(run)
    size = mcap.stat().st_size
    resource.prlimit(run.processes["recorder"], resource.RLIMIT_FSIZE, (size, size))


def delete_run_dir(run: FaultRun) -> None:
    shutil.rmtree(run.run_dir)


def _tool(run: FaultRun, *args: str, timeout: float = 90.0) -> subprocess.CompletedProcess:
    done = subprocess.run(quad_argv(*args), capture_output=True, text=True, timeout=timeout)
    last = (done.stderr or done.stdout).strip().splitlines()[-1:] or [""]
    run.notes.append(f"quad {' '.join(args[:5])}: exit {done.returncode}: {last[0][:200]}")
    return done


@contextlib.contextmanager
def plant_paused(run: FaultRun):
    """The plant stopped (SIGSTOP) while a tool starts and finds the graph, resumed after. A tool needs many
    seconds for that on a loaded machine (measured: up to 50 s with three graphs and other test suites
    running), longer than a short run lasts; with the plant stopped, the lockstep graph waits (the
    stop_plant fault shows it completes unharmed) and its CPU is the tool's. The tool faults run with
    input deadlines long enough for that wait (TOOL)."""
    pid = run.processes["plant"]
    os.kill(pid, signal.SIGSTOP)
    try:
        yield
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGCONT)


#: What a tool says on stdout (its other lines there are Fast DDS's own log, e.g. a transient SHM port error).
TOOL_WORDS = ("connected", "answering")


def _next_word(proc: subprocess.Popen) -> str:
    """The tool's next line that is one of TOOL_WORDS ('' when it ends first)."""
    for line in proc.stdout:
        if line.strip() in TOOL_WORDS:
            return line.strip()
    return ""


def _start_tool(run: FaultRun, *args: str) -> tuple[subprocess.Popen, str]:
    """Start ``quad ARGS`` and wait until it says it is connected; (process, what it said)."""
    proc = subprocess.Popen(quad_argv(*args), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    return proc, _next_word(proc)


def _finish_tool(run: FaultRun, proc: subprocess.Popen, first: str, expect: str, args) -> str:
    """Wait for a tool started by _start_tool; its last line. A problem if it failed or never said ``expect``."""
    out, err = proc.communicate(timeout=120)
    last = ([ln for ln in out.strip().splitlines() if ln.startswith("{")] or [first])[-1]  # its JSON result
    run.notes.append(f"quad {' '.join(args[:5])}: exit {proc.returncode}: {(last or err.strip())[:200]}")
    if proc.returncode != 0 or not first.startswith(expect):
        _problem(run, f"{args[0]} {args[1]} failed: {(first + ' ' + err).strip()[-300:]}")
    return last


def injector(*flags: str):
    """``quad faults inject RUN_DIR FLAGS`` against the live run: connected while the plant waits, then it
    injects once the graph ticks again."""
    def action(run: FaultRun) -> None:
        args = ("faults", "inject", str(run.run_dir), *flags)
        with plant_paused(run):
            proc, first = _start_tool(run, *args)
        _finish_tool(run, proc, first, "connected", args)
    return action


def replace_commands_with_nan(run: FaultRun) -> None:
    """An insider answers every state with a NaN command, and the attitude controller hangs (SIGSTOP): the
    plant gets nothing but rejected commands."""
    args = ("faults", "inject", str(run.run_dir), "--flood", "wrench-nan-now", "--seconds", "4")
    with plant_paused(run):
        proc, first = _start_tool(run, *args)
    # Once it answers states (the plant ticks again), the controller stops: from then on only NaN commands.
    stopped = first == "connected" and _next_word(proc) == "answering"
    if stopped:
        os.kill(run.processes["attitude_controller"], signal.SIGSTOP)
    _finish_tool(run, proc, first, "connected", args)
    if stopped:  # it goes on, so that it ends normally with the run and its summary counts what it sent
        os.kill(run.processes["attitude_controller"], signal.SIGCONT)


def replay_into_run(run: FaultRun) -> None:
    """``quad replay --domain-id D`` of an earlier run into this live run's leased domain: refused."""
    domain = (read_json(run.run_dir / "run.json") or {})["domain_id"]
    source = run.run_dir.parent / "_replay_source"
    with plant_paused(run):
        done = _tool(run, "replay", str(source), "--domain-id", str(domain), "--disable-keyboard-controls")
    if done.returncode != 2 or "leased" not in done.stderr:
        _problem(run, f"replay into a leased domain was not refused: exit {done.returncode}: "
                      f"{done.stderr.strip()[-200:]}")


def gain_overflow(run: FaultRun) -> None:
    """The values that overflowed the attitude law (OverflowError; every command non-finite) are refused."""
    with plant_paused(run):
        for name, value in (("nftsmc.exponent_q", "1.0e+308"), ("nftsmc.rho", "[1e308, 1e308, 1e308]")):
            done = _tool(run, "param", "--run", str(run.run_dir), "set", "attitude_controller", name, value)
            if done.returncode != 1 or "refused" not in done.stderr:
                _problem(run, f"set {name} {value} was not refused: exit {done.returncode}: "
                              f"{done.stderr.strip()[-200:]}")


def param_burst(run: FaultRun) -> None:
    """A burst of list, get and describe calls on every controller, from one client as fast as they are
    answered, while a real-time graph flies. The client connects while the graph flies too (the run is
    long enough for that): a real-time plant stopped for the seconds a tool takes to connect is a fault of
    its own (the stop_plant faults), and after one of 2.6 s the position node lost its reference for 65
    ticks and the failsafe ended the run (measured)."""
    args = ("faults", "burst", str(run.run_dir), "150")
    proc, first = _start_tool(run, *args)
    if first.startswith("connected"):
        proc.stdin.write("go\n")
        proc.stdin.flush()
    last = _finish_tool(run, proc, first, "connected", args)
    try:
        counts = json.loads(last)
    except ValueError:
        return
    run.notes.append(f"burst: {counts}")
    if counts.get("unanswered") or not counts.get("answered"):
        _problem(run, f"burst not answered: {counts}")
