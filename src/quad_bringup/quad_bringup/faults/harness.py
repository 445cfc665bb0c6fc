"""Running faults: one fault through ``quad run`` (run_fault), judged by what it left behind (judge), and a
suite of them two at a time (run_suite)."""

from __future__ import annotations

import contextlib
import functools
import math
import os
import shlex
import signal
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from quad_bringup.faults.actions import replay_into_run
from quad_bringup.faults.base import (
    INJECTED_FRAME,
    RUN_TIMEOUT_S,
    Fault,
    FaultResult,
    FaultRun,
    fast_settings,
    plant_time,
    quad_argv,
    wait_for,
)
from quad_recording.run_files import read_json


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
    (docs/faults.md). Not graph.realtime_catch_up: catching up the seconds a stopped plant missed, back to
    back on stale commands, tipped the vehicle over (measured: param_burst_realtime when it still stopped
    the plant while its tool connected, 4.1 s, tilt_limit 0.16 s after the plant resumed)."""
    from quad_bringup.scheduling import check_priority
    from quad_common.errors import LaunchError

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
            context.processes = wait_for(lambda: (read_json(run_dir / "run.json") or {}).get("processes"), 60.0,
                                          "run.json with the process ids", proc)
            context.extra["action_at_s"] = wait_for(
                lambda: (t := plant_time(run_dir)) >= fault.at_s and t, 90.0, f"plant progress to t = {fault.at_s} s",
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
    judge(result, run_dir, context)
    if result.status == "unknown":
        result.notes.append(out.strip()[-500:])
    return result


def judge(result: FaultResult, run_dir: Path, context: FaultRun) -> None:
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
    if result.fault.realtime and metrics:  # what a late or early real-time end needs to be read from outside
        scheduling = " ".join(realtime_scheduling()) or "SCHED_OTHER (chrt -f not allowed)"
        failsafe = (metrics.get("failsafe") or {}).get("detail")
        result.notes.append(f"scheduling {scheduling}; deadlines {metrics.get('deadlines')}; failsafe {failsafe}")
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
        from quad_recording.bag_recover import recover
        from quad_recording.bag_tools import BagError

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
    from quad_recording.bag import read_messages

    bad = 0
    undecodable: dict[str, int] = {}  # the injected broken bytes: not a value anyone forwarded
    for topic, _, msg in read_messages(bag_dir, None, undecodable):
        if topic in ("/diagnostics", "/clock"):
            continue
        if getattr(getattr(msg, "header", None), "frame_id", None) == INJECTED_FRAME:
            continue
        if not _all_finite(msg):
            bad += 1
    return bad


def _all_finite(obj, depth: int = 0) -> bool:
    """Every float of a decoded message (nested messages, sequences, NumPy arrays) is finite; stops at the
    first that is not."""
    if isinstance(obj, float):
        return math.isfinite(obj)
    if hasattr(obj, "dtype"):
        return obj.dtype.kind != "f" or bool(np.isfinite(obj).all())
    if depth < 8 and hasattr(obj, "__dataclass_fields__"):
        for name in obj.__dataclass_fields__:
            if not _all_finite(getattr(obj, name), depth + 1):
                return False
    elif depth < 8 and isinstance(obj, (list, tuple)):
        for item in obj:
            if not _all_finite(item, depth + 1):
                return False
    return True


def _replay_source(runs_dir: Path) -> None:
    """A small recorded run for the replay fault to play (once per suite)."""
    source = runs_dir / "_replay_source"
    if not source.exists():
        subprocess.run(quad_argv("run", "--duration", "0.5", "--runs-dir", str(runs_dir), "--run-id", source.name,
                                 "--quiet", *fast_settings()), capture_output=True, timeout=RUN_TIMEOUT_S)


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
