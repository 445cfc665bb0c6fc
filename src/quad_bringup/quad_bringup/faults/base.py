"""The fault model: what a fault is (Fault), what one run of it holds (FaultRun) and what it ended as
(FaultResult), with the harness's small shared helpers."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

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
        problem of its own (judge)."""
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


def wait_for(condition, timeout_s: float, what: str, proc: subprocess.Popen | None = None):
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


def plant_time(run_dir: Path) -> float:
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
    return [sys.executable, "-m", "quad_cli.cli", *args]


def fast_settings() -> list[str]:
    return [arg for s in FAST for arg in ("--set", s)]
