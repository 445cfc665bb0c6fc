"""Command-line faults: ``quad run`` and ``quad faults`` given bad input or a hostile environment, judged by
exit code and a one-line message without a traceback."""

from __future__ import annotations

import fcntl
import json
import os
import re
import shlex
import subprocess
from pathlib import Path

from quad_bringup.faults.base import RUN_TIMEOUT_S, Fault, FaultResult, fast_settings, quad_argv
from quad_recording.run_files import read_json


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
                     *fast_settings())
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
                              "--quiet", *fast_settings()), env={"QUAD_DDS_LOCK_DIR": str(locks)})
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
