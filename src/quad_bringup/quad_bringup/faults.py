"""``quad faults``: the fault-injection suite. Each fault is tried from outside, the way a hostile or unlucky
user would: on a short scenario through the whole graph (``quad run``, a process of its own, so each run
leases its own DDS domain and partition), applied once the plant is ticking, or against the command line
itself. Each is judged by what it left behind:

* the run's exit status (``metrics.json: exit_status``) against the one expected, or for a command-line
  fault the exit code and a one-line message without a traceback;
* its findings (run_status: deaths, losses, surplus, foreign writers, rejections, ...) against those
  expected: every expected one present and no other, so nothing recorded was lost or polluted unless that
  is the fault;
* the bag: valid (it opens, or after a recorder fault it recovers), and no non-finite value in it outside
  the injected messages;
* the suspect the plant named, where a node was stopped or killed, and checks of the fault's own.

    quad faults [--only NAME ...] [--runs-dir DIR] [--jobs N] [--json]
    quad faults inject RUN_DIR [--outsider] [--flood KIND --seconds S --rate HZ]   (the injector)

Faults run ``--jobs`` at a time (default 2; each run has its own DDS domain and partition, so they do not
see each other), the real-time ones afterwards, one at a time (they need the CPU on time). The tests run a
subset through :func:`run_suite`. docs/faults.md describes the fault model and shows the last table.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import functools
import json
import math
import os
import re
import resource
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from quad_bringup.run_files import read_json

#: Marks every injected message of an insider (header.frame_id), so checks of the bag can tell them apart.
INJECTED_FRAME = "fault_injection"
RUN_TIMEOUT_S = 180.0  # wall clock for one fault run, start-up included; a run that exceeds it is a hang
DISCOVERY_TIMEOUT_S = 60.0  # a tool (the injector) finding the graph on a loaded machine
#: Most faults fly at 250/50 Hz (as the real-time test does): half the ticks of the paper's rates, so the
#: suite's concurrent runs keep up on two cores; nothing they test depends on the rate.
FAST = ("/**.timing.outer_rate_hz=50", "/**.timing.inner_rate_hz=250")
#: Simulation time of a run that the fault itself must end (Fault.run_duration_s).
ENDS_EARLY_DURATION_S = 20.0


@dataclass
class FaultRun:
    """What an action gets: the run being faulted."""

    fault: Fault
    run_dir: Path
    processes: dict[str, int]
    proc: subprocess.Popen
    notes: list[str]
    extra: dict = field(default_factory=dict)  # what an action found out, for the checks


@dataclass(frozen=True)
class Fault:
    name: str
    description: str
    expected: str  # the exit status the run must end with; for a command-line fault: "exit N"
    item: str = ""  # the item of issue 15 it reproduces
    findings: frozenset = frozenset()  # findings that must be present
    may: frozenset = frozenset()  # findings that may be present too
    suspect: str | None = None  # the node the plant must name
    duration_s: float | None = None  # simulation time; None: run_duration_s decides
    at_s: float = 1.0  # applied once the plant reports this simulation time (past the start's transient)
    settings: tuple[str, ...] = FAST
    realtime: bool = False  # `quad run --realtime` (runs alone: it needs the CPU on time)
    compose: bool = False
    layout: str | None = None  # `quad run --layout` (quad_bringup.layouts)
    action: Callable[[FaultRun], None] | None = None
    check: Callable[[FaultResult, dict, Path], list[str]] | None = None  # problems, [] if fine
    cli: Callable[[Fault, Path], FaultResult] | None = None  # a command-line fault (no graph of its own)
    namespace: str | None = None  # run inside `unshare -r -m` with this tmpfs ("disk:3m", "shm:2m")
    injected: bool = False  # insider messages marked INJECTED_FRAME are in the bag
    bag: bool = True  # a valid (or recoverable) bag is expected; False: the fault takes it away

    @property
    def solo(self) -> bool:
        return self.realtime

    @property
    def run_duration_s(self) -> float:
        """The run's --duration. A fault that must end the run itself (an action, an expected status other
        than completed) gets a long one: the harness sees the plant's time only in its progress lines (at
        most one per 0.5 s of wall time), so on a fast machine a lockstep run at RTF 4 is 2 s of simulation
        further on when the action lands; a 3 s run had ended by then once (kill_inner_container in CI).
        When the fault works the run ends long before; an action that came too close to the end is a
        problem of its own (_judge)."""
        if self.duration_s is not None:
            return self.duration_s
        return ENDS_EARLY_DURATION_S if self.action is not None and self.expected != "completed" else 3.0


@dataclass
class FaultResult:
    fault: Fault
    status: str = "unknown"
    detail: str = ""
    findings: tuple[str, ...] = ()
    bag_valid: bool | None = None  # None: no bag expected (a command-line fault)
    messages_lost: int | None = None
    rejected: int = 0
    non_finite_outputs: int | None = None
    suspect: str | None = None
    wall_s: float = 0.0
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    run_dir: Path | None = None
    lost_per_topic: dict | None = None  # after a recorder death: published minus recovered, per topic

    @property
    def ok(self) -> bool:
        f = self.fault
        found = set(self.findings)
        return (self.status == f.expected and f.findings <= found <= f.findings | f.may
                and self.bag_valid is not False and not self.non_finite_outputs
                and (f.suspect is None or self.suspect == f.suspect) and not self.problems)

    def row(self) -> dict:
        return {"fault": self.fault.name, "item": self.fault.item, "expected": self.fault.expected,
                "observed": self.status, "ok": self.ok, "findings": list(self.findings),
                "bag_valid": self.bag_valid, "messages_lost": self.messages_lost, "rejected": self.rejected,
                "non_finite_outputs": self.non_finite_outputs, "suspect": self.suspect,
                "wall_s": round(self.wall_s, 1), "detail": self.detail, "problems": self.problems,
                "notes": self.notes, "run_dir": str(self.run_dir) if self.run_dir else None}


# -- Running the graph under a fault -------------------------------------------------------------------------

def _wait_for(condition, timeout_s: float, what: str, proc: subprocess.Popen | None = None):
    """Poll ``condition()`` until it returns something true; raises TimeoutError naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"the run ended before {what} (exit {proc.returncode})")
        time.sleep(0.05)
    raise TimeoutError(f"no {what} within {timeout_s} s")


def _plant_time(run_dir: Path) -> float:
    """The simulation time of the plant's last progress line (it logs one every 250 ticks, at most
    every 0.5 s of wall time); -1 before the first."""
    for log in sorted((run_dir / "logs").glob("*.log")):  # the plant's process: its own, or a container
        try:
            text = log.read_text(errors="replace")
        except OSError:
            continue
        times = re.findall(r"progress t=([0-9.]+) s", text)
        if times:
            return float(times[-1])
    return -1.0


def quad_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "quad_bringup.cli", *args]


def run_argv(fault: Fault, runs_dir: Path, run_id: str) -> list[str]:
    argv = quad_argv("run", "--duration", str(fault.run_duration_s), "--runs-dir", str(runs_dir), "--run-id", run_id,
                     "--quiet")
    for setting in fault.settings:
        argv += ["--set", setting]
    if fault.realtime:
        argv.append("--realtime")
        argv += realtime_scheduling()
    if fault.compose:
        argv.append("--compose")
    if fault.layout:
        argv += ["--layout", fault.layout]
    return argv


#: SCHED_FIFO priority of a real-time fault's processes (quad run --priority), where the machine allows it.
REALTIME_PRIORITY = 20


@functools.cache
def realtime_scheduling() -> tuple[str, ...]:
    """What a real-time fault runs with: SCHED_FIFO, as a real-time deployment would (docs/architecture.md,
    real time), where chrt -f is allowed; nothing otherwise. Without it a real-time run on two cores shared
    with the suite's other job and whatever else runs lost its margin: every tick late by a steady 0.19 s,
    and the vehicle tipped over (tilt_limit) or one late command ended the run before the fault showed
    (docs/faults.md). Not graph.realtime_catch_up: param_burst_realtime stops the plant while its tool
    connects (plant_paused), and catching up those seconds back to back on stale commands tipped the
    vehicle over (measured: 4.1 s stopped, tilt_limit 0.16 s after it resumed)."""
    from quad_bringup.errors import LaunchError
    from quad_bringup.graph_run import check_priority

    try:
        check_priority(REALTIME_PRIORITY)
    except LaunchError:
        return ()
    return ("--priority", str(REALTIME_PRIORITY))


def _namespaced(fault: Fault, runs_dir: Path) -> tuple[list[str], Path]:
    """``quad run`` inside a user and mount namespace of its own (``unshare -r -m``: no root needed), with a
    small tmpfs mounted over the runs directory (``disk``: a full disk, for real) or over /dev/shm
    (``shm``). The run directory is copied out when the run ends (the namespace's mounts vanish with it).
    Returns (argv, where the run directory ends up)."""
    kind, size = fault.namespace.split(":")
    inner_runs = runs_dir / f"{fault.name}.mnt"
    inner_runs.mkdir(parents=True, exist_ok=True)
    target = inner_runs if kind == "disk" else Path("/dev/shm")
    run = shlex.join(run_argv(fault, inner_runs, fault.name))
    script = (f"mount -t tmpfs -o size={size} quad-fault {shlex.quote(str(target))} && {run}; rc=$?; "
              f"cp -a {shlex.quote(str(inner_runs / fault.name))} {shlex.quote(str(runs_dir / fault.name))}; "
              "exit $rc")
    return ["unshare", "-r", "-m", "sh", "-c", script], runs_dir / fault.name


def run_fault(fault: Fault, runs_dir: Path) -> FaultResult:
    """Run one fault; the verdict from what it left behind."""
    runs_dir = Path(runs_dir)
    if fault.cli is not None:
        started = time.monotonic()
        result = fault.cli(fault, runs_dir)
        result.wall_s = time.monotonic() - started
        return result
    run_dir = runs_dir / fault.name
    result = FaultResult(fault, run_dir=run_dir)
    if fault.namespace:
        argv, run_dir = _namespaced(fault, runs_dir)
    else:
        argv = run_argv(fault, runs_dir, fault.name)
    started = time.monotonic()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    # The run's output is read while it runs: a launcher blocked on a full pipe would stall the graph.
    output: list[str] = []
    reader = threading.Thread(target=lambda: output.append(proc.stdout.read()), daemon=True)
    reader.start()
    context = FaultRun(fault, run_dir, {}, proc, result.notes)
    try:
        if fault.action is not None:
            context.processes = _wait_for(lambda: (read_json(run_dir / "run.json") or {}).get("processes"), 60.0,
                                          "run.json with the process ids", proc)
            context.extra["action_at_s"] = _wait_for(
                lambda: (t := _plant_time(run_dir)) >= fault.at_s and t, 90.0, f"plant progress to t = {fault.at_s} s",
                proc)
            result.notes.append(f"action at t = {context.extra['action_at_s']:g} s (the plant's last progress line)")
            fault.action(context)
        proc.wait(timeout=RUN_TIMEOUT_S)
    except (subprocess.TimeoutExpired, TimeoutError, RuntimeError, OSError) as err:
        result.notes.append(f"{type(err).__name__}: {err}")
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # the quad run process; its children get PDEATHSIG
        proc.wait()
    reader.join(timeout=10)
    out = "".join(output)
    result.wall_s = time.monotonic() - started
    if "Traceback" in out:
        result.problems.append("a traceback reached the user")
    _judge(result, run_dir, context)
    if result.status == "unknown":
        result.notes.append(out.strip()[-500:])
    return result


def _judge(result: FaultResult, run_dir: Path, context: FaultRun) -> None:
    metrics = read_json(run_dir / "metrics.json") or {}
    if not metrics:
        result.problems.append("no metrics.json")
    result.status = metrics.get("exit_status", "unknown")
    acted_at = context.extra.get("action_at_s")
    end = metrics.get("end_time_s")
    flew_to_the_end = end is not None and end >= result.fault.run_duration_s - 1e-6
    if acted_at is not None and flew_to_the_end and end - acted_at < 0.5:  # the action in its last half second
        result.problems.append(f"the action came at t = {acted_at:g} s, {end - acted_at:.2f} s before the run's "
                               f"end (t = {end:g} s): too late to judge; give the fault a longer duration_s")
    result.detail = metrics.get("detail", "")
    result.findings = tuple((metrics.get("verdict") or {}).get("findings", ()))
    result.messages_lost = metrics.get("messages_lost")
    result.rejected = sum(sum(per_topic.values()) for per_topic in (metrics.get("rejected_inputs") or {}).values())
    result.suspect = (metrics.get("failsafe") or {}).get("suspect")
    run_info = read_json(run_dir / "run.json") or {}
    if metrics and not run_info.get("finished"):
        result.problems.append("run.json does not say finished")
    bag = run_dir / "bag"
    if not result.fault.bag:
        result.bag_valid = None
    elif "bag_error" not in metrics and (bag / "metadata.yaml").exists():
        result.bag_valid = True
    else:  # the recorder died: its completed chunks must be recoverable
        from quad_bringup.bag_tools import BagError, recover

        try:
            report = recover(bag, run_dir / "bag_recovered")
            result.bag_valid = report["total"] > 0 and not report["corrupt"]
            lost = report.get("lost_messages")
            result.messages_lost = sum(lost.values()) if lost else None
            result.lost_per_topic = lost
            result.notes.append(f"recovered {report['total']} messages into {report['output']}")
            bag = run_dir / "bag_recovered"
        except BagError as err:
            result.bag_valid = False
            result.notes.append(f"no valid bag: {err}")
    if result.bag_valid and result.fault.bag:
        try:
            result.non_finite_outputs = count_non_finite(bag)
        except Exception as err:  # a bag that opens but does not read is not valid
            result.bag_valid = False
            result.notes.append(f"bag unreadable: {type(err).__name__}: {err}")
    if result.fault.check is not None and metrics:
        result.problems += result.fault.check(result, metrics, run_dir) or []
    result.problems += context.extra.get("problems", [])


def count_non_finite(bag_dir: Path) -> int:
    """Messages in a bag (outside the injected ones) with a NaN or infinite float field."""
    from quad_bringup.bag import read_messages

    def floats(obj, depth=0):
        if isinstance(obj, float):
            yield obj
        elif depth < 8 and hasattr(obj, "__dataclass_fields__"):
            for name in obj.__dataclass_fields__:
                yield from floats(getattr(obj, name), depth + 1)
        elif isinstance(obj, (list, tuple)):
            for item in obj:
                yield from floats(item, depth + 1)
        elif hasattr(obj, "dtype") and obj.dtype.kind == "f":
            yield from (float(v) for v in obj.ravel())

    bad = 0
    undecodable: dict[str, int] = {}  # the injected broken bytes: not a value anyone forwarded
    for topic, _, msg in read_messages(bag_dir, None, undecodable):
        if topic in ("/diagnostics", "/clock"):
            continue
        if getattr(getattr(msg, "header", None), "frame_id", None) == INJECTED_FRAME:
            continue
        if any(not math.isfinite(v) for v in floats(msg)):
            bad += 1
    return bad


# -- Actions -----------------------------------------------------------------------------------------------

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


def signal_launcher(sig: int):
    def action(run: FaultRun) -> None:
        run.proc.send_signal(sig)
    return action


def quiesce_then_kill_recorder(run: FaultRun) -> None:
    """SIGSTOP the plant (the lockstep graph falls quiet), wait longer than the recorder's flush period,
    then SIGKILL the recorder: what it loses can be told apart from what was published after its death."""
    os.kill(run.processes["plant"], signal.SIGSTOP)
    time.sleep(1.5)
    os.kill(run.processes["recorder"], signal.SIGKILL)


def cap_recorder_file_size(run: FaultRun) -> None:
    mcap = run.run_dir / "bag" / "bag.mcap"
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
    answered, while a real-time graph flies (the client connects while the plant waits)."""
    args = ("faults", "burst", str(run.run_dir), "150")
    with plant_paused(run):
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


# -- Checks of a fault's own ---------------------------------------------------------------------------------

def _death(process: str, how: str = "killed by SIGKILL"):
    def check(result, metrics, run_dir):
        deaths = metrics.get("deaths") or []
        if [d["process"] for d in deaths] != [process] or deaths[0]["how"] != how:
            return [f"deaths {deaths}, expected {process} {how}"]
        return []
    return check


def _took(nodes: list[str]):
    """The one death took these nodes with it (a container of a layout)."""
    def check(result, metrics, run_dir):
        deaths = metrics.get("deaths") or []
        return [] if deaths and deaths[0].get("nodes") == nodes else [f"deaths {deaths}, expected nodes {nodes}"]
    return check


def _failsafe_ran_both_phases(result, metrics, run_dir):
    fs = metrics.get("failsafe") or {}
    if not fs:
        return ["no failsafe record"]
    rate = metrics["ticks"] / metrics["end_time_s"] if metrics.get("end_time_s") else 0.0
    expected = fs["tick"] + round((fs["hold_s"] + fs["hover_s"]) * rate)
    return [] if metrics["ticks"] >= expected - 1 else [f"ticks {metrics['ticks']} < {expected}: the failsafe "
                                                          "did not run through hold and hover"]


def _all_of(*checks):
    def check(result, metrics, run_dir):
        return [p for c in checks for p in c(result, metrics, run_dir)]
    return check


def _rejected_as_expected():
    """Exactly the rejections one injection causes (expected_rejections: from the topic table, so a node
    that subscribes to a corrupted topic counts without this check changing)."""
    def check(result, metrics, run_dir):
        n = expected_rejections()
        return [] if result.rejected == n else [f"{result.rejected} rejections, expected {n}"]
    return check


def _nothing_reached_the_graph(result, metrics, run_dir):
    """An outsider's messages: none received, none recorded, the writer reported."""
    problems = []
    if result.rejected:
        problems.append(f"{result.rejected} foreign messages reached the nodes and were rejected")
    if metrics.get("messages_surplus"):
        problems.append(f"foreign messages in the bag: {metrics['messages_surplus']}")
    if not any(w.get("node") == "_NODE_NAME_UNKNOWN_" for w in metrics.get("foreign_publishers") or []):
        problems.append("the foreign writer was not reported")
    return problems


def _tracking_within(limit_m: float):
    def check(result, metrics, run_dir):
        errors = {axis: (metrics.get("tracking") or {}).get(axis, {}).get("max_abs") for axis in ("x", "y", "z")}
        bad = {a: e for a, e in errors.items() if e is None or not e < limit_m}
        return [f"tracking error beyond {limit_m} m: {bad}"] if bad else []
    return check


def _stalled(process: str, at_least_s: float):
    def check(result, metrics, run_dir):
        stall = (metrics.get("stalls") or {}).get(process) or {}
        return [] if stall.get("max_s", 0.0) >= at_least_s else [f"{process}'s stall not recorded: {stall}"]
    return check


def _shared_memory_off(result, metrics, run_dir):
    info = read_json(run_dir / "run.json") or {}
    return [] if info.get("shared_memory") is False else ["the run did not fall back to UDP"]


def _recovered_loss(zero: bool):
    def check(result, metrics, run_dir):
        # /diagnostics aside: the nodes report their stall during the quiet period itself.
        data = {t: n for t, n in (result.lost_per_topic or {}).items() if t != "/diagnostics" and n}
        if zero and (result.lost_per_topic is None or data):
            return [f"messages lost after a quiet flush period: {data or 'not counted'}"]
        if not zero and not result.messages_lost:
            return ["the recover report counts no loss"]
        return []
    return check


def _metrics_despite_the_gap(result, metrics, run_dir):
    return [] if "tracking" in metrics else [f"no metrics: {metrics.get('metrics_error')}"]


def _bag_counts_match(result, metrics, run_dir):
    problems = []
    for topic, n in (metrics.get("messages") or {}).items():
        if not n.get("not_counted") and n["published"] != n["recorded"]:
            problems.append(f"{topic}: published {n['published']}, recorded {n['recorded']}")
    return problems


def _detail_names(word: str):
    def check(result, metrics, run_dir):
        return [] if word in metrics.get("detail", "") else [f"the detail does not name {word}"]
    return check


# -- Command-line faults ------------------------------------------------------------------------------------

def _one_line_error(done: subprocess.CompletedProcess, code: int, words: str) -> list[str]:
    """The command failed the way a user should see it: exit ``code``, one line on stderr naming the
    problem (``words``: a regex), no traceback."""
    err = done.stderr.strip()
    problems = []
    if done.returncode != code:
        problems.append(f"exit {done.returncode}, expected {code}")
    if "Traceback" in err or "Traceback" in done.stdout:
        problems.append("a traceback reached the user")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if len(lines) != 1 or not re.search(words, lines[0]):
        problems.append(f"stderr is not one line naming {words!r}: {err[-300:]!r}")
    return problems


def _cli_result(fault: Fault, done: subprocess.CompletedProcess, problems: list[str], run_dir=None) -> FaultResult:
    result = FaultResult(fault, status=f"exit {done.returncode}", bag_valid=None, run_dir=run_dir)
    result.detail = (done.stderr.strip().splitlines() or [""])[-1][:200]
    result.problems += problems
    return result


def _cli(argv, env=None, timeout=RUN_TIMEOUT_S) -> subprocess.CompletedProcess:
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=dict(os.environ, **(env or {})))


def _fast_settings() -> list[str]:
    return [arg for s in FAST for arg in ("--set", s)]


def cli_existing_run_dir(fault: Fault, runs_dir: Path) -> FaultResult:
    where = runs_dir / fault.name
    (where / "taken").mkdir(parents=True)
    done = _cli(quad_argv("run", "--runs-dir", str(where), "--run-id", "taken", "--quiet"))
    problems = _one_line_error(done, 2, "already exists")
    if list((where / "taken").iterdir()):
        problems.append("the existing run directory was written into")
    return _cli_result(fault, done, problems, where)


def cli_same_run_id(fault: Fault, runs_dir: Path) -> FaultResult:
    """Two graph runs with the same --run-id at once: one flies, the other is refused with a message."""
    where = runs_dir / fault.name
    argv = quad_argv("run", "--duration", "1", "--runs-dir", str(where), "--run-id", "same", "--quiet",
                     *_fast_settings())
    procs = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    done = [subprocess.CompletedProcess(argv, p.returncode, *p.communicate(timeout=RUN_TIMEOUT_S)) for p in procs]
    done = [subprocess.CompletedProcess(argv, p.returncode, d.stdout, d.stderr) for p, d in zip(procs, done)]
    codes = sorted(d.returncode for d in done)
    problems = [] if codes == [0, 2] else [f"exit codes {codes}, expected [0, 2]"]
    refused = [d for d in done if d.returncode == 2]
    if refused:
        problems += _one_line_error(refused[0], 2, "already exists")
    result = _cli_result(fault, refused[0] if refused else done[0], problems, where / "same")
    result.status = "exit " + "+".join(map(str, codes))
    return result


def cli_concurrent_default_ids(fault: Fault, runs_dir: Path) -> FaultResult:
    """Eight runs started at once without --run-id: each gets a directory of its own."""
    where = runs_dir / fault.name
    argv = quad_argv("run", "--in-process", "--duration", "0.2", "--runs-dir", str(where), "--quiet")
    procs = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(8)]
    errors = [p.communicate(timeout=RUN_TIMEOUT_S)[1] for p in procs]
    codes = [p.returncode for p in procs]
    dirs = sorted(p.name for p in where.iterdir()) if where.exists() else []
    result = FaultResult(fault, status="exit " + "+".join(sorted(set(map(str, codes)))), bag_valid=None,
                         run_dir=where, detail=f"{len(dirs)} run directories: {', '.join(dirs)}")
    if codes != [0] * 8 or len(dirs) != 8:
        result.problems.append(f"exit codes {codes}, {len(dirs)} run directories")
    if any("Traceback" in e for e in errors):
        result.problems.append("a traceback reached the user")
    return result


def cli_read_only_runs_dir(fault: Fault, runs_dir: Path) -> FaultResult:
    where = runs_dir / fault.name
    where.mkdir(parents=True)
    run = shlex.join(quad_argv("run", "--runs-dir", str(where / "runs"), "--quiet"))
    done = _cli(["unshare", "-r", "-m", "sh", "-c",
                 f"mount -t tmpfs -o ro,size=1m quad-fault {shlex.quote(str(where))} && {run}"])
    return _cli_result(fault, done, _one_line_error(done, 2, "cannot create.*(Read-only|Permission)"), where)


def cli_leases_exhausted(fault: Fault, runs_dir: Path) -> FaultResult:
    """Every DDS domain lease held: a message, and no run directory left behind."""
    where = runs_dir / fault.name
    locks = where / "locks"
    locks.mkdir(parents=True)
    held = []
    try:
        for domain in range(1, 101):
            fd = os.open(locks / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o644)
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held.append(fd)
        done = _cli(quad_argv("run", "--runs-dir", str(where / "runs"), "--quiet"),
                    env={"QUAD_DDS_LOCK_DIR": str(locks)})
    finally:
        for fd in held:
            os.close(fd)
    problems = _one_line_error(done, 2, "no free ROS_DOMAIN_ID")
    if (where / "runs").exists() and any((where / "runs").iterdir()):
        problems.append(f"a run directory was left behind: {list((where / 'runs').iterdir())}")
    return _cli_result(fault, done, problems, where)


def cli_unusable_lock_entries(fault: Fault, runs_dir: Path) -> FaultResult:
    """99 of the 100 lock entries are directories: the run takes the one usable ID and flies. The usable
    one is a domain this process holds in the real lock directory, so no other run is in it."""
    from quad_bringup.dds import allocate_domain_id

    where = runs_dir / fault.name
    locks = where / "locks"
    locks.mkdir(parents=True)
    with allocate_domain_id(purpose="quad faults: unusable lock entries") as lease:
        for domain in range(1, 101):
            if domain != int(lease):
                (locks / f"{domain}.lock").mkdir()
        done = _cli(quad_argv("run", "--duration", "1", "--runs-dir", str(where / "runs"), "--run-id", "run",
                              "--quiet", *_fast_settings()), env={"QUAD_DDS_LOCK_DIR": str(locks)})
    run_info = read_json(where / "runs" / "run" / "run.json") or {}
    result = _cli_result(fault, done, [], where / "runs" / "run")
    if done.returncode != 0 or run_info.get("domain_id") != int(lease):
        result.problems.append(f"exit {done.returncode}, domain {run_info.get('domain_id')} (expected "
                               f"{int(lease)}): {done.stderr[-300:]}")
    if "Traceback" in done.stderr:
        result.problems.append("a traceback reached the user")
    return result


def cli_wrong_rmw(fault: Fault, runs_dir: Path) -> FaultResult:
    done = _cli(quad_argv("run", "--runs-dir", str(runs_dir / fault.name), "--quiet"),
                env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"})
    return _cli_result(fault, done, _one_line_error(done, 2, "RMW_IMPLEMENTATION=rmw_cyclonedds_cpp is not installed"))


def cli_inject_into_finished_run(fault: Fault, runs_dir: Path) -> FaultResult:
    where = runs_dir / fault.name
    where.mkdir(parents=True)
    (where / "run.json").write_text(json.dumps({"domain_id": 7, "finished": True}))
    done = _cli(quad_argv("faults", "inject", str(where)))
    return _cli_result(fault, done, _one_line_error(done, 2, "has finished"), where)


# -- The suite -------------------------------------------------------------------------------------------

#: A node lost during the start's transient leaves the failsafe's zero torques a vehicle still turning: a
#: kill at t = 1.0 s ended in tilt_limit during the hover (250/50 Hz), as one at 0.5 s did with hover_s = 1.
#: In real time at 250/50 Hz the pitch swings at up to 6 rad/s until about t = 2.2 s (measured, with and
#: without this branch's changes alike), so the real-time kills come later still.
AFTER_TRANSIENT_S = 1.5
AFTER_TRANSIENT_REALTIME_S = 2.5


#: The plant's real-time command deadline for a killed node other than the attitude node: that fault is
#: about the attitude node's stale input (graph.realtime_input_deadline_s), not about the attitude node's
#: own punctuality, which kill_attitude_controller_realtime checks at the default 50 ms. With 50 ms here a
#: single late command of the (healthy) attitude node ended the run first, naming it, in 1 of 2 full
#: suites on a quiet 2-core machine (load 2.5-4.6): every tick of that run was 0.19 s behind schedule.
OUTER_KILL_REALTIME_DEADLINE_S = 0.15


def _killed(process: str, realtime: bool = False, item: str = "") -> Fault:
    mode = " of a real-time run" if realtime else ""
    settings = FAST
    if realtime and process != "attitude_controller":
        settings = FAST + (f"plant.failsafe.realtime_deadline_s={OUTER_KILL_REALTIME_DEADLINE_S}",)
    return Fault(f"kill_{process}{'_realtime' if realtime else ''}", f"SIGKILL the {process.replace('_', ' ')}{mode}",
                 "node_lost", item, findings=frozenset({"deaths"}), suspect=process, action=kill(process),
                 realtime=realtime, duration_s=5.0 if realtime else None, settings=settings,
                 at_s=AFTER_TRANSIENT_REALTIME_S if realtime else AFTER_TRANSIENT_S,
                 check=_all_of(_death(process), _failsafe_ran_both_phases))


def _stopped(process: str, seconds: float) -> Fault:
    return Fault(f"stop_{process}", f"SIGSTOP the {process.replace('_', ' ')} for {seconds:g} s (a hang), then "
                 "SIGCONT", "node_lost", "2", suspect=process, action=pause(process, seconds),
                 at_s=AFTER_TRANSIENT_S, check=_failsafe_ran_both_phases)


#: A fault through a tool (an injector, quad param), connected while the plant waits (plant_paused): the
#: other nodes' input deadline and the plant's failsafe deadline are long enough for that wait.
TOOL = {"duration_s": 4.0, "at_s": 0.5, "settings": FAST + ("plant.failsafe.deadline_s=20",
                                                              "/**.graph.input_timeout_s=60")}
#: What an insider's bad messages leave: rejections, the injected messages beyond what the graph published,
#: the injector as a writer the topic table does not name, and its undecodable bytes in the bag.
INSIDER = frozenset({"rejected_inputs", "messages_surplus", "foreign_publishers", "undecodable_messages"})

FAULTS: tuple[Fault, ...] = (
    # An insider (the run's own partition, as a faulty node would be): every kind of bad message.
    Fault("bad_messages", "NaN, inf, absurd values, broken structure and undecodable bytes on every node input, "
          "from a writer inside the run's partition", "completed", "5", findings=INSIDER,
          action=injector(), injected=True,
          check=_all_of(_rejected_as_expected(), _tracking_within(0.2)), **TOOL),
    Fault("rejected_command_stream", "an insider answers every state with a NaN command and the attitude "
          "controller hangs: nothing but rejected commands", "input_rejected", "3", suspect="attitude_controller",
          findings=INSIDER - {"undecodable_messages"},
          action=replace_commands_with_nan, injected=True, check=_failsafe_ran_both_phases,
          # Past the start's transient, as the kills: stopped at t = 0.5 s (TOOL's time) the failsafe's hold
          # and hover ended in tilt_limit in 2 of 5 runs, depending on where in the transient the stop fell.
          **{**TOOL, "at_s": AFTER_TRANSIENT_S, "duration_s": None}),
    # Outsiders: a program in the run's domain without its partition.
    Fault("foreign_wrench_flood", "a foreign node publishing plausible wrenches at 2 kHz into the run's domain",
          "completed", "4", findings=frozenset({"foreign_publishers"}),
          action=injector("--outsider", "--flood", "wrench", "--seconds", "4", "--rate", "2000"),
          check=_all_of(_nothing_reached_the_graph, _tracking_within(0.2)), **TOOL),
    Fault("foreign_nan_odometry", "a foreign node sending NaN odometry stamped for the coming ticks",
          "completed", "5", findings=frozenset({"foreign_publishers"}),
          action=injector("--outsider", "--flood", "odom-nan", "--seconds", "4", "--rate", "500"),
          check=_nothing_reached_the_graph, **TOOL),
    Fault("foreign_future_flood", "a foreign node sending plausible odometry with random future stamps at 3 kHz",
          "completed", "5", findings=frozenset({"foreign_publishers"}),
          action=injector("--outsider", "--flood", "odom-future", "--seconds", "4", "--rate", "3000"),
          check=_nothing_reached_the_graph, **TOOL),
    Fault("replay_into_live_run", "quad replay --domain-id of the live run's leased domain", "completed", "4",
          action=replay_into_run, **TOOL),
    # Processes killed.
    _killed("attitude_controller"),
    _killed("altitude_controller"),
    _killed("position_controller"),
    _killed("disturbance_observer"),
    _killed("reference"),
    _killed("attitude_controller", realtime=True),
    _killed("altitude_controller", realtime=True, item="1"),
    Fault("kill_plant", "SIGKILL the plant", "plant_lost", findings=frozenset({"deaths"}), action=kill("plant"),
          check=_death("plant")),
    Fault("kill_recorder", "SIGKILL the recorder", "recorder_lost", findings=frozenset({"deaths"}),
          action=kill("recorder"), check=_all_of(_death("recorder"), _recovered_loss(zero=False))),
    Fault("kill_recorder_quiet", "SIGKILL the recorder 1.5 s after the graph fell quiet (plant stopped)",
          "recorder_lost", findings=frozenset({"deaths"}), action=quiesce_then_kill_recorder,
          check=_recovered_loss(zero=True)),
    Fault("kill_container", "SIGKILL the container of a --compose run", "container_exit_-9",
          findings=frozenset({"deaths"}), compose=True, action=kill("container"), check=_death("container")),
    Fault("kill_inner_container", "SIGKILL the inner-loop container (observer + attitude) of a --layout loops run",
          "node_lost", findings=frozenset({"deaths"}), layout="loops", action=kill("inner"), at_s=AFTER_TRANSIENT_S,
          check=_all_of(_death("inner"), _took(["disturbance_observer", "attitude_controller"]),
                        _failsafe_ran_both_phases)),
    Fault("kill_io_container", "SIGKILL the plant + recorder container of a --layout loops run", "plant_lost",
          findings=frozenset({"deaths"}), layout="loops", action=kill("io"), at_s=AFTER_TRANSIENT_S,
          check=_all_of(_death("io"), _took(["plant", "recorder"]))),
    # Processes that hang, and resume.
    Fault("stop_plant", "SIGSTOP the plant for 2.5 s (lockstep), then SIGCONT", "completed", "2",
          action=pause("plant", 2.5), duration_s=6.0, check=_all_of(_stalled("plant", 2.0), _bag_counts_match)),
    Fault("stop_plant_realtime", "SIGSTOP the plant of a real-time run for 0.08 s, then SIGCONT", "completed", "2",
          realtime=True, action=pause("plant", 0.08), check=_bag_counts_match),
    _stopped("attitude_controller", 3.0),
    _stopped("altitude_controller", 3.0),
    # Whether the writers' histories (1000 messages) overflow in 5 s depends on how fast the graph ticks
    # meanwhile: a loss is counted when there is one, and the metrics hold across the gap.
    Fault("stop_recorder", "SIGSTOP the recorder for 5 s, then SIGCONT", "completed", "8",
          may=frozenset({"messages_lost"}), action=pause("recorder", 5.0), duration_s=8.0,
          check=_all_of(_stalled("recorder", 4.0), _metrics_despite_the_gap)),
    # Signals from outside.
    Fault("term_plant", "SIGTERM the plant", "plant_stopped", "8", action=kill("plant", signal.SIGTERM),
          check=_detail_names("SIGTERM")),
    # A run long enough that the recorder's bounded drain (5 s while messages keep coming) ends before it.
    Fault("term_recorder", "SIGTERM the recorder (it must drain, close the bag and stop)", "recorder_stopped", "8",
          may=frozenset({"messages_lost"}), action=kill("recorder", signal.SIGTERM), duration_s=15.0),
    Fault("term_launcher", "SIGTERM to quad run (as `timeout` sends it)", "interrupted", "8",
          action=signal_launcher(signal.SIGTERM), check=_all_of(_detail_names("SIGTERM"), _bag_counts_match)),
    Fault("hup_launcher", "SIGHUP to quad run (its terminal closed)", "interrupted", "8",
          action=signal_launcher(signal.SIGHUP), check=_all_of(_detail_names("SIGHUP"), _bag_counts_match)),
    # Gains.
    Fault("gain_overflow", "quad param set nftsmc.exponent_q 1.0e+308 and nftsmc.rho [1e308]*3 on a live run",
          "completed", "3", action=gain_overflow, **TOOL),
    Fault("param_burst_realtime", "a burst of list, get and describe calls during a real-time run", "completed",
          "12", realtime=True, action=param_burst, duration_s=10.0, at_s=0.1),
    # Files and the environment.
    Fault("run_dir_deleted", "the run directory deleted while the graph flies", "run_dir_lost", "7",
          action=delete_run_dir, may=frozenset({"messages_lost", "metrics_error"}), bag=False),
    Fault("disk_full", "the recorder's file size capped at its current size (RLIMIT_FSIZE)", "recorder_failed", "7",
          may=frozenset({"messages_lost"}), action=cap_recorder_file_size),
    Fault("disk_full_tmpfs", "the runs directory on a 3 MiB tmpfs that fills up mid-run (a real full disk)",
          "recorder_failed", "7", may=frozenset({"messages_lost"}), namespace="disk:3m", duration_s=6.0),
    Fault("shm_full", "/dev/shm of 2 MiB: the run falls back to UDP instead of dying of SIGBUS", "completed", "9",
          namespace="shm:2m", duration_s=1.0, check=_shared_memory_off),
    Fault("compose_completes", "a --compose run: the container's normal exit is no death", "completed", "10",
          compose=True, duration_s=1.0, check=_bag_counts_match),
    # The command line.
    Fault("existing_run_dir", "quad run into an existing run directory (graph mode)", "exit 2", "6",
          cli=cli_existing_run_dir),
    Fault("same_run_id_twice", "two graph runs with the same --run-id at once", "exit 0+2", "6", cli=cli_same_run_id),
    Fault("concurrent_default_ids", "eight runs started at once without --run-id", "exit 0", "6",
          cli=cli_concurrent_default_ids),
    Fault("read_only_runs_dir", "a read-only runs directory", "exit 2", "7", cli=cli_read_only_runs_dir),
    Fault("leases_exhausted", "every DDS domain lease held", "exit 2", "9", cli=cli_leases_exhausted),
    Fault("unusable_lock_entries", "99 of the 100 domain lock entries are directories", "exit 0", "9",
          cli=cli_unusable_lock_entries),
    Fault("wrong_rmw", "RMW_IMPLEMENTATION=rmw_cyclonedds_cpp (not installed)", "exit 2", "9", cli=cli_wrong_rmw),
    Fault("inject_into_finished_run", "quad faults inject on a finished run", "exit 2", "12",
          cli=cli_inject_into_finished_run),
)
BY_NAME = {f.name: f for f in FAULTS}


def _replay_source(runs_dir: Path) -> None:
    """A small recorded run for the replay fault to play (once per suite)."""
    source = runs_dir / "_replay_source"
    if not source.exists():
        subprocess.run(quad_argv("run", "--duration", "0.5", "--runs-dir", str(runs_dir), "--run-id", source.name,
                                 "--quiet", *_fast_settings()), capture_output=True, timeout=RUN_TIMEOUT_S)


def run_suite(faults, runs_dir: Path, jobs: int = 2, progress=lambda text: None) -> list[FaultResult]:
    """Run ``faults``: the ones that may share the machine ``jobs`` at a time, then the real-time ones alone.
    Results in the order given."""
    runs_dir = Path(runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    faults = list(faults)
    if any(f.action is replay_into_run for f in faults):
        _replay_source(runs_dir)
    results: dict[str, FaultResult] = {}
    lock = threading.Lock()

    def one(fault: Fault) -> None:
        progress(f"  {fault.name}: {fault.description} ...")
        result = run_fault(fault, runs_dir)
        with lock:
            results[fault.name] = result
        progress(f"  {fault.name}: {result.status} ({'ok' if result.ok else 'FAILED'}, {result.wall_s:.0f} s)")

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        list(pool.map(one, [f for f in faults if not f.solo]))
    for fault in faults:
        if fault.solo:
            one(fault)
    return [results[f.name] for f in faults]


def format_table(results: list[FaultResult]) -> str:
    header = ("fault", "item", "expected", "observed", "verdict", "findings", "bag", "lost", "rejected", "suspect",
              "wall s")
    rows = [header]
    for r in results:
        rows.append((r.fault.name, r.fault.item or "-", r.fault.expected, r.status, "ok" if r.ok else "FAILED",
                     ", ".join(r.findings) or "-", {True: "valid", False: "BROKEN", None: "-"}[r.bag_valid],
                     "-" if r.messages_lost is None else str(r.messages_lost), str(r.rejected), r.suspect or "-",
                     f"{r.wall_s:.1f}"))
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows]
    return "\n".join([lines[0], "  ".join("-" * w for w in widths), *lines[1:]])


# -- The injector: bad messages and floods -------------------------------------------------------------------

def _corruptions():
    """(topic, field description, function that makes a message of that topic implausible) per injection."""
    from quad_common import messages
    from quad_common.frames import OdometryFields, ReferenceSample, Wrench
    from quad_common.topics import (
        ACCEL_XY,
        ACCEL_Z,
        DISTURBANCE_ESTIMATE,
        ODOM,
        ODOM_OUTER,
        REFERENCE,
        WRENCH,
    )

    nan, inf = float("nan"), float("inf")
    level = OdometryFields((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def odom(ns, **change):
        fields = level._replace(**change)
        msg = messages.odometry_msg(fields, ns)
        msg.header.frame_id = INJECTED_FRAME
        return msg

    def reference(ns, value):
        sample = ReferenceSample(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, value, 0.0, 0.0, 0.0)
        msg = messages.reference_msg([sample] * 5, ns, 2_000_000)
        msg.header.frame_id = INJECTED_FRAME
        return msg

    def accel(ns, x, y, z):
        msg = messages.accel_msg(ns, x, y, z)
        msg.header.frame_id = INJECTED_FRAME
        return msg

    def empty_reference(ns):
        msg = reference(ns, 0.0)
        msg.points = []
        return msg

    def truncated_wrench(ns):
        """Bytes no decoder accepts (the stamp is intact, so the nodes know which tick it claims)."""
        from rclpy.serialization import serialize_message

        return serialize_message(messages.wrench_msg(ns, Wrench(1.0, 0.0, 0.0, 0.0), INJECTED_FRAME))[:40]

    return [
        (ODOM, "pose.position.x = NaN", lambda ns: odom(ns, position=(nan, 0.0, 0.0))),
        (ODOM, "orientation norm 2", lambda ns: odom(ns, orientation=(0.0, 0.0, 0.0, 2.0))),
        (ODOM_OUTER, "twist.angular.z = inf", lambda ns: odom(ns, angular_body=(0.0, 0.0, inf))),
        (REFERENCE, "acceleration x = 1e12", lambda ns: reference(ns, 1e12)),
        (REFERENCE, "no points", empty_reference),
        (ACCEL_Z, "Vz = NaN", lambda ns: accel(ns, 0.0, 0.0, nan)),
        (ACCEL_XY, "Vx = -inf", lambda ns: accel(ns, -inf, 0.0, 0.0)),
        (DISTURBANCE_ESTIMATE, "estimate = 1e9",
         lambda ns: messages.vector3_msg(ns, INJECTED_FRAME, 1e9, 0.0, 0.0)),
        (WRENCH, "force.z = NaN", lambda ns: messages.wrench_msg(ns, Wrench(nan, 0.0, 0.0, 0.0), INJECTED_FRAME)),
        (WRENCH, "torque.x = 1e9", lambda ns: messages.wrench_msg(ns, Wrench(1.0, 1e9, 0.0, 0.0), INJECTED_FRAME)),
        (WRENCH, "truncated CDR (40 bytes)", truncated_wrench),
    ]


def expected_rejections() -> int:
    """Rejections one injection causes: each corrupted message, once per node subscribed to its topic."""
    return sum(sum(1 for node in topic.subscribers if node != "recorder") for topic, _, _ in _corruptions())


def _floods():
    """Flood kind -> (topic, function (stamp_ns, rng) -> message)."""
    from quad_common import messages
    from quad_common.frames import OdometryFields, Wrench
    from quad_common.topics import ODOM, WRENCH

    plausible = OdometryFields((0.3, -0.2, 1.0), (0.0, 0.0, 0.0, 1.0), (0.5, 0.0, 0.0), (0.0, 0.0, 0.0))
    nan = float("nan")
    return {
        # Plausible commands that would fly the vehicle sideways: hover thrust and a roll torque.
        "wrench": (WRENCH, lambda ns, rng: messages.wrench_msg(ns, Wrench(4.77, 0.05, 0.0, 0.0), INJECTED_FRAME)),
        "odom-nan": (ODOM, lambda ns, rng: messages.odometry_msg(plausible._replace(position=(nan, 0.0, 0.0)), ns)),
        "odom-future": (ODOM, lambda ns, rng: messages.odometry_msg(plausible,
                                                                    ns + rng.randrange(1, 4000) * 2_000_000)),
        # A NaN command for the tick the graph is at (the injector answers each state it hears).
        "wrench-nan-now": (WRENCH, lambda ns, rng: messages.wrench_msg(ns, Wrench(nan, 0.0, 0.0, 0.0),
                                                                       INJECTED_FRAME)),
    }


def _timing_of(run_dir: Path):
    from quad_common.params import read_parameter_file
    from quad_common.shared_params import timing_from_params

    return timing_from_params(read_parameter_file(Path(run_dir) / "params.yaml")["plant"])


def inject(run_dir: str | Path, ticks_ahead: int = 40, spacing: int = 7, outsider: bool = False,
           flood: str | None = None, seconds: float = 2.0, rate_hz: float = 1000.0, say=lambda text: None) -> dict:
    """Publish into the run's graph. An insider (default) joins the run's partition, as a faulty node
    would; an ``outsider`` joins only its domain, as any other program could.

    Without ``flood``: each corruption once, stamped ``ticks_ahead + i * spacing`` ticks past the current
    simulation time (so it meets the graph's own message of that tick), once its publisher has matched
    every subscriber the topic table names. With ``flood``: that kind of message at ``rate_hz`` for
    ``seconds`` (an outsider never matches anyone, so it waits only until it sees the graph's writers),
    or, for ``wrench-nan-now``, one answer to every state it hears. Returns {topic: messages sent}."""
    import random

    import rclpy

    from quad_bringup.dds import graph_environment
    from quad_bringup.param_tool import ToolError, join_run_domain
    from quad_common.messages import stamp_ns
    from quad_common.node_support import messages_type
    from quad_common.topics import CLOCK, ODOM, to_rclpy_qos

    join_run_domain(str(run_dir))
    if outsider:  # the run's domain and transports, not its partition
        info = read_json(Path(run_dir) / "run.json") or {}
        os.environ.update(graph_environment(info["domain_id"], info.get("network", False)))
    timing = _timing_of(run_dir)
    floods = _floods()
    if flood is not None and flood not in floods:
        raise ToolError(f"unknown flood {flood!r} (known: {', '.join(floods)})")
    items = [(floods[flood][0], flood, floods[flood][1])] if flood else _corruptions()
    rclpy.init(args=[])  # not our command line (rcl would read it as ROS arguments)
    node = rclpy.create_node("fault_injector")
    try:
        now_ns = []
        node.create_subscription(messages_type(CLOCK), CLOCK.name, lambda m: now_ns.append(stamp_ns(m.clock)),
                                 to_rclpy_qos(CLOCK.qos))
        publishers = {}
        for topic, _, _ in items:
            if topic.name not in publishers:
                publishers[topic.name] = (topic, node.create_publisher(messages_type(topic), topic.name,
                                                                       to_rclpy_qos(topic.qos)))
        deadline = time.monotonic() + DISCOVERY_TIMEOUT_S
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if outsider:  # it cannot hear /clock: it sees the graph's writers instead
                if all(node.get_publishers_info_by_topic(name) for name in publishers):
                    break
                continue
            # Every subscriber but the plant's, which the fault suite holds stopped while a tool connects.
            if all(pub.get_subscription_count() >= len(set(topic.subscribers) - {"plant"})
                   for topic, pub in publishers.values()):
                break
        else:
            short = [f"{topic.name} ({pub.get_subscription_count()}/{len(topic.subscribers)})"
                     for topic, pub in publishers.values() if pub.get_subscription_count() < len(topic.subscribers)]
            raise TimeoutError(f"the graph did not show up within {DISCOVERY_TIMEOUT_S} s (subscribers short: "
                               f"{', '.join(short) or 'none'})")
        sent: dict[str, int] = {}
        if flood == "wrench-nan-now":  # answer every state stamped k with a command stamped k
            topic, _, make = items[0]
            pub = publishers[topic.name][1]

            def answer(msg):
                if not sent:
                    say("answering")
                pub.publish(make(stamp_ns(msg.header.stamp), None))
                sent[topic.name] = sent.get(topic.name, 0) + 1

            node.create_subscription(messages_type(ODOM), ODOM.name, answer, to_rclpy_qos(ODOM.qos))
            say("connected")
            deadline = time.monotonic() + DISCOVERY_TIMEOUT_S
            while not sent and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            end = time.monotonic() + seconds
            while sent and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.05)
            if not sent:
                raise TimeoutError(f"no state to answer within {DISCOVERY_TIMEOUT_S} s")
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
            return sent
        say("connected")
        if not outsider:  # the current simulation time (the next /clock) and every subscriber, the plant's too
            now_ns.clear()
            deadline = time.monotonic() + DISCOVERY_TIMEOUT_S
            while time.monotonic() < deadline and not (now_ns and all(
                    pub.get_subscription_count() >= len(topic.subscribers) for topic, pub in publishers.values())):
                rclpy.spin_once(node, timeout_sec=0.05)
            if not now_ns:
                raise TimeoutError(f"no /clock within {DISCOVERY_TIMEOUT_S} s")
        if flood:
            topic, _, make = items[0]
            rng, period = random.Random(1), 1.0 / rate_hz
            base = timing.tick_of_ns(now_ns[-1]) if now_ns else 0
            start = time.monotonic()
            i = 0
            while time.monotonic() - start < seconds:
                tick = base + int((time.monotonic() - start) * timing.inner_rate_hz)
                publishers[topic.name][1].publish(make(timing.tick_time_ns(tick + 1), rng))
                sent[topic.name] = sent.get(topic.name, 0) + 1
                i += 1
                time.sleep(max(0.0, start + i * period - time.monotonic()))
            return sent
        first = timing.tick_of_ns(now_ns[-1]) + ticks_ahead
        for i, (topic, _, make) in enumerate(items):
            tick = first + i * spacing
            if topic.rate == "outer":
                tick -= tick % timing.outer_every  # outer topics are stamped at outer ticks
            publishers[topic.name][1].publish(make(timing.tick_time_ns(tick)))
            sent[topic.name] = sent.get(topic.name, 0) + 1
        for _, pub in publishers.values():
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
        return sent
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def burst(run_dir: str | Path, calls: int, say=lambda text: None, wait=lambda: None) -> dict:
    """``calls`` parameter requests (list, get of every parameter, describe) spread over the controllers of
    the run, each sent when the previous one is answered; how many were answered within 10 s each."""
    import rclpy
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import qos_profile_parameters

    from quad_bringup.param_tool import join_run_domain

    join_run_domain(str(run_dir))
    rclpy.init(args=[])  # not our command line (rcl would read it as ROS arguments)
    node = rclpy.create_node("quad_param_burst")
    answered = unanswered = misses_in_row = 0
    try:
        clients = [AsyncParameterClient(node, name, qos_profile=qos_profile_parameters) for name in
                   ("attitude_controller", "altitude_controller", "position_controller")]
        for client in clients:
            if not client.wait_for_services(timeout_sec=DISCOVERY_TIMEOUT_S):
                raise TimeoutError(f"no parameter services of {client.remote_node_name}")
        say("connected")
        wait()  # until told to go (the fault suite resumes the plant first)
        names: dict[str, list[str]] = {}
        for i in range(calls):
            if misses_in_row >= 3:
                break  # nobody answers any more (the run ended): no point waiting 10 s for each of the rest
            client = clients[i % len(clients)]
            known = names.get(client.remote_node_name)
            kind = i // len(clients) % 3
            future = (client.list_parameters() if known is None or kind == 0 else
                      client.get_parameters(known) if kind == 1 else client.describe_parameters(known))
            rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
            if not future.done():
                unanswered += 1
                misses_in_row += 1
                continue
            answered += 1
            misses_in_row = 0
            if known is None:
                names[client.remote_node_name] = list(future.result().result.names)
        return {"answered": answered, "unanswered": unanswered}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


# -- The command ------------------------------------------------------------------------------------------------

def cmd_faults(args) -> int:
    from quad_bringup.param_tool import ToolError

    if args.action in ("inject", "burst"):
        if not args.run:
            print(f"quad: error: quad faults {args.action} needs the run directory", file=sys.stderr)
            return 2
        try:
            if args.action == "burst":
                print(json.dumps(burst(args.run, int(args.calls), say=lambda text: print(text, flush=True),
                                       wait=sys.stdin.readline)))
            else:
                print(json.dumps(inject(args.run, outsider=args.outsider, flood=args.flood, seconds=args.seconds,
                                        rate_hz=args.rate, say=lambda text: print(text, flush=True))))
        except (ToolError, TimeoutError, OSError, KeyError, ValueError) as err:
            print(f"quad: error: {err}", file=sys.stderr)
            return 2
        return 0
    unknown = [n for n in args.only if n not in BY_NAME]
    if unknown:
        print(f"quad: error: unknown fault(s) {unknown} (known: {', '.join(BY_NAME)})", file=sys.stderr)
        return 2
    chosen = [BY_NAME[n] for n in args.only] if args.only else list(FAULTS)
    runs_dir = Path(args.runs_dir) if args.runs_dir else Path(tempfile.mkdtemp(prefix="quad-faults-"))
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        print(f"quad: error: cannot create {runs_dir}: {err.strerror}", file=sys.stderr)
        return 2
    taken = [f.name for f in chosen if (runs_dir / f.name).exists()]
    if taken:
        print(f"quad: error: {runs_dir} already holds runs {taken}; choose another --runs-dir", file=sys.stderr)
        return 2
    started = time.monotonic()
    results = run_suite(chosen, runs_dir, args.jobs,
                        progress=(lambda text: None) if args.json else
                        (lambda text: print(text, file=sys.stderr, flush=True)))
    if args.json:
        print(json.dumps([r.row() for r in results], indent=2))
    else:
        print(format_table(results))
        for r in results:
            for line in r.problems + ([] if r.ok else r.notes):
                print(f"  {r.fault.name}: {line}")
        print(f"{sum(r.ok for r in results)} of {len(results)} faults ended as expected in "
              f"{time.monotonic() - started:.0f} s; runs in {runs_dir}")
    return 0 if all(r.ok for r in results) else 3


def add_commands(sub) -> None:
    """Register ``quad faults`` on ``quad``'s subparsers."""
    p = sub.add_parser("faults", help="run the fault-injection suite and print a table of outcomes")
    p.add_argument("action", nargs="?", choices=("run", "inject", "burst"), default="run",
                   help="run (default): the suite; inject RUN_DIR: publish bad messages into a running graph")
    p.add_argument("run", nargs="?", default=None, help=argparse.SUPPRESS)
    p.add_argument("calls", nargs="?", default="100", help=argparse.SUPPRESS)
    p.add_argument("--only", action="append", default=[], metavar="FAULT",
                   help=f"run only this fault (repeatable): {', '.join(BY_NAME)}")
    p.add_argument("--runs-dir", default=None, help="where the fault runs go (default: a new temporary directory)")
    p.add_argument("--jobs", type=int, default=2, help="faults run at the same time (real-time ones run alone)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--outsider", action="store_true", help="inject: join the run's domain but not its partition")
    p.add_argument("--flood", default=None, help="inject: a flood of this kind (" + ", ".join(
        ("wrench", "odom-nan", "odom-future", "wrench-nan-now")) + ")")
    p.add_argument("--seconds", type=float, default=2.0, help="inject: how long the flood lasts")
    p.add_argument("--rate", type=float, default=1000.0, help="inject: messages per second of the flood")
    p.set_defaults(handler=cmd_faults)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="quad_bringup.faults")
    add_commands(parser.add_subparsers(dest="command", required=False))
    args = parser.parse_args(["faults", *(argv if argv is not None else sys.argv[1:])])
    return args.handler(args)


if __name__ == "__main__":
    from quad_bringup import faults as _faults  # one copy of the module (see quad_bringup.cli)

    sys.exit(_faults.main())
