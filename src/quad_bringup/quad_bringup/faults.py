"""``quad faults``: the fault-injection suite. Each fault runs on a short paper scenario through the whole
graph (``quad run``, a process of its own, so each run leases its own DDS domain), is applied once the
plant is ticking, and is judged by what the run left behind: its exit status against the expected one,
whether the bag is valid (or, after a recorder death, recoverable), how many messages were lost, and,
for bad input, that no non-finite value reached the bag outside the injected messages.

    quad faults [--only NAME ...] [--runs-dir DIR] [--json]
    quad faults inject RUN_DIR          (internal: the bad-message publisher of the ``bad_messages`` fault)

The tests run a subset through :func:`run_fault`. docs/faults.md describes the fault model.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from quad_bringup.run_files import read_json

#: Marks every injected message (header.frame_id), so checks of the bag can tell them apart.
INJECTED_FRAME = "fault_injection"
RUN_TIMEOUT_S = 120.0  # wall clock for one fault run, start-up included; a run that exceeds it is a hang


@dataclass(frozen=True)
class Fault:
    name: str
    description: str
    expected: str  # the exit status the run must end with
    duration_s: float = 4.0
    at_s: float = 1.5  # applied once the plant reports this simulation time (past the start's transient)
    settings: tuple[str, ...] = ()  # extra --set overrides
    kill: str | None = None  # process to SIGKILL once the plant is ticking
    inject: bool = False  # publish bad messages into the running graph
    file_size_limit: bool = False  # cap the recorder's file size (RLIMIT_FSIZE): a full disk
    # SIGSTOP the plant this long before the kill: the lockstep graph falls quiet, so what the recorder
    # loses can be told apart from what was published after its death (the plant stays stopped; quad run
    # escalates to SIGKILL when it stops the run)
    quiesce_s: float = 0.0
    realtime: bool = False  # `quad run --realtime`: the plant paced by the wall clock, nobody waits


FAULTS: tuple[Fault, ...] = (
    # Longer, and from early on: the injector is a DDS participant of its own and needs a few seconds to
    # discover the graph; with 4 s from t = 1.5 s some of its messages came after a node had finished.
    Fault("bad_messages", "NaN, inf, absurd values and broken structure on every node input", "completed",
          inject=True, duration_s=10.0, at_s=0.5),
    Fault("kill_attitude_controller", "SIGKILL the attitude controller mid-run", "node_lost",
          kill="attitude_controller"),
    Fault("kill_altitude_controller", "SIGKILL the altitude controller mid-run (the attitude node stalls too)",
          "node_lost", kill="altitude_controller"),
    Fault("kill_disturbance_observer", "SIGKILL the observer mid-run", "node_lost", kill="disturbance_observer"),
    # Real time at 250/50 Hz, as tests/test_graph.py flies it: seven processes keep up on two cores there.
    Fault("kill_attitude_realtime", "SIGKILL the attitude controller of a real-time run (250/50 Hz)", "node_lost",
          kill="attitude_controller", realtime=True,
          settings=("/**.timing.outer_rate_hz=50", "/**.timing.inner_rate_hz=250")),
    Fault("kill_plant", "SIGKILL the plant mid-run", "plant_lost", kill="plant"),
    Fault("kill_recorder", "SIGKILL the recorder mid-run", "recorder_lost", kill="recorder"),
    Fault("kill_recorder_quiet", "SIGKILL the recorder 1.5 s after the graph fell quiet (plant stopped)",
          "recorder_lost", kill="recorder", quiesce_s=1.5),
    Fault("disk_full", "the recorder's file size capped at its current size (RLIMIT_FSIZE)", "recorder_failed",
          file_size_limit=True),
)
BY_NAME = {f.name: f for f in FAULTS}

#: Who the suspect must be (the plant's failsafe names it) for each killed controller.
EXPECTED_SUSPECT = {"attitude_controller": "attitude_controller", "altitude_controller": "altitude_controller",
                    "disturbance_observer": "disturbance_observer"}


@dataclass
class FaultResult:
    fault: Fault
    status: str = "unknown"
    detail: str = ""
    bag_valid: bool = False
    messages_lost: int | None = None
    rejected: int = 0
    non_finite_outputs: int | None = None
    suspect: str | None = None
    wall_s: float = 0.0
    notes: list[str] = field(default_factory=list)
    run_dir: Path | None = None

    @property
    def ok(self) -> bool:
        return (self.status == self.fault.expected and self.bag_valid and not self.non_finite_outputs
                and (self.fault.kill not in EXPECTED_SUSPECT or self.suspect == EXPECTED_SUSPECT[self.fault.kill])
                and (not self.fault.inject or self.rejected == expected_rejections()))

    def row(self) -> dict:
        return {"fault": self.fault.name, "expected": self.fault.expected, "observed": self.status,
                "ok": self.ok, "bag_valid": self.bag_valid, "messages_lost": self.messages_lost,
                "rejected": self.rejected, "non_finite_outputs": self.non_finite_outputs, "suspect": self.suspect,
                "wall_s": round(self.wall_s, 1), "detail": self.detail, "notes": self.notes,
                "run_dir": str(self.run_dir) if self.run_dir else None}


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
    try:
        text = (run_dir / "logs" / "plant.log").read_text(errors="replace")
    except OSError:
        return -1.0
    times = re.findall(r"progress t=([0-9.]+) s", text)
    return float(times[-1]) if times else -1.0


def run_fault(fault: Fault, runs_dir: Path) -> FaultResult:
    """Run one fault on a short scenario; the verdict from what the run left behind."""
    run_dir = Path(runs_dir) / fault.name
    result = FaultResult(fault, run_dir=run_dir)
    argv = [sys.executable, "-m", "quad_bringup.cli", "run", "--duration", str(fault.duration_s), "--runs-dir",
            str(runs_dir), "--run-id", fault.name, "--quiet"]
    for setting in fault.settings:
        argv += ["--set", setting]
    if fault.realtime:
        argv.append("--realtime")
    started = time.monotonic()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    injector = None
    try:
        processes = _wait_for(lambda: (read_json(run_dir / "run.json") or {}).get("processes"), 60.0,
                              "run.json with the process ids", proc)
        _wait_for(lambda: _plant_time(run_dir) >= fault.at_s, 60.0, f"plant progress to t = {fault.at_s} s", proc)
        if fault.quiesce_s:
            os.kill(processes["plant"], signal.SIGSTOP)
            time.sleep(fault.quiesce_s)
        if fault.kill:
            os.kill(processes[fault.kill], signal.SIGKILL)
        if fault.inject:
            injector = subprocess.run([sys.executable, "-m", "quad_bringup.faults", "inject", str(run_dir)],
                                      capture_output=True, text=True, timeout=60)
            if injector.returncode != 0:
                result.notes.append(f"injector failed: {injector.stderr.strip()[-300:]}")
        if fault.file_size_limit:
            mcap = run_dir / "bag" / "bag.mcap"
            size = mcap.stat().st_size
            resource.prlimit(processes["recorder"], resource.RLIMIT_FSIZE, (size, size))
        out, _ = proc.communicate(timeout=RUN_TIMEOUT_S)
    except (subprocess.TimeoutExpired, TimeoutError, RuntimeError) as err:
        result.notes.append(f"{type(err).__name__}: {err}")
        proc.kill()  # the quad run process; its ProcessGroup's children get PDEATHSIG
        out, _ = proc.communicate()
    result.wall_s = time.monotonic() - started
    _judge(result, run_dir, injected=injector is not None)
    if result.status == "unknown":
        result.notes.append(out.strip()[-500:])
    return result


def _judge(result: FaultResult, run_dir: Path, injected: bool) -> None:
    metrics = read_json(run_dir / "metrics.json") or {}
    result.status = metrics.get("exit_status", "unknown")
    result.detail = metrics.get("detail", "")
    result.messages_lost = metrics.get("messages_lost")
    result.rejected = sum(sum(per_topic.values()) for per_topic in (metrics.get("rejected_inputs") or {}).values())
    result.suspect = (metrics.get("failsafe") or {}).get("suspect")
    bag = run_dir / "bag"
    if "bag_error" not in metrics and (bag / "metadata.yaml").exists():
        result.bag_valid = True
        if injected:
            result.non_finite_outputs = count_non_finite(bag)
        return
    # The recorder died: its completed chunks must be recoverable.
    from quad_bringup.bag_tools import BagError, recover

    try:
        report = recover(bag, run_dir / "bag_recovered")
    except BagError as err:
        result.notes.append(f"recover failed: {err}")
        return
    result.bag_valid = report["total"] > 0 and not report["corrupt"]
    lost = report.get("lost_messages")
    result.messages_lost = sum(lost.values()) if lost else None
    result.notes.append(f"recovered {report['total']} messages into {report['output']}")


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


# The bad-message publisher -------------------------------------------------------------------------------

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


def inject(run_dir: str | Path, ticks_ahead: int = 40, spacing: int = 7) -> dict:
    """Publish each corruption once into the run's graph, stamped ``ticks_ahead + i * spacing`` ticks past
    the current simulation time (so it meets the graph's own message of that tick), after its publisher
    has matched every subscriber the topic table names. Returns {topic: messages published}."""
    import rclpy

    from quad_bringup.param_tool import join_run_domain
    from quad_common.messages import stamp_ns
    from quad_common.node_support import messages_type
    from quad_common.shared_params import timing_from_params
    from quad_common.topics import CLOCK, to_rclpy_qos

    join_run_domain(str(run_dir))
    import yaml

    params = yaml.safe_load((Path(run_dir) / "params.yaml").read_text())["plant"]["ros__parameters"]
    timing = timing_from_params({"timing.inner_rate_hz": params["timing"]["inner_rate_hz"],
                                 "timing.outer_rate_hz": params["timing"]["outer_rate_hz"]})
    corruptions = _corruptions()
    rclpy.init(args=None)
    node = rclpy.create_node("fault_injector")
    try:
        now_ns = []
        node.create_subscription(messages_type(CLOCK), CLOCK.name, lambda m: now_ns.append(stamp_ns(m.clock)),
                                 to_rclpy_qos(CLOCK.qos))
        publishers = {}
        for topic, _, _ in corruptions:
            if topic.name not in publishers:
                publishers[topic.name] = (topic, node.create_publisher(messages_type(topic), topic.name,
                                                                       to_rclpy_qos(topic.qos)))
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            matched = all(pub.get_subscription_count() >= len(topic.subscribers)
                          for topic, pub in publishers.values())
            if now_ns and matched:
                break
        else:
            raise TimeoutError("the graph's subscribers or /clock did not show up within 20 s")
        first = timing.tick_of_ns(now_ns[-1]) + ticks_ahead
        sent: dict[str, int] = {}
        for i, (topic, _, make) in enumerate(corruptions):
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


# The command ------------------------------------------------------------------------------------------------

def format_table(results: list[FaultResult]) -> str:
    header = ("fault", "expected", "observed", "verdict", "bag valid", "lost", "rejected", "non-finite out",
              "suspect", "wall s")
    rows = [header]
    for r in results:
        rows.append((r.fault.name, r.fault.expected, r.status, "ok" if r.ok else "FAILED",
                     "yes" if r.bag_valid else "no", "-" if r.messages_lost is None else str(r.messages_lost),
                     str(r.rejected), "-" if r.non_finite_outputs is None else str(r.non_finite_outputs),
                     r.suspect or "-", f"{r.wall_s:.1f}"))
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows]
    return "\n".join([lines[0], "  ".join("-" * w for w in widths), *lines[1:]])


def cmd_faults(args) -> int:
    if args.action == "inject":
        if not args.run:
            print("quad: error: quad faults inject needs the run directory", file=sys.stderr)
            return 2
        print(json.dumps(inject(args.run)))
        return 0
    unknown = [n for n in args.only if n not in BY_NAME]
    if unknown:
        print(f"quad: error: unknown fault(s) {unknown} (known: {', '.join(BY_NAME)})", file=sys.stderr)
        return 2
    chosen = [BY_NAME[n] for n in args.only] if args.only else list(FAULTS)
    runs_dir = Path(args.runs_dir) if args.runs_dir else Path(tempfile.mkdtemp(prefix="quad-faults-"))
    runs_dir.mkdir(parents=True, exist_ok=True)
    taken = [f.name for f in chosen if (runs_dir / f.name).exists()]
    if taken:
        print(f"quad: error: {runs_dir} already holds runs {taken}; choose another --runs-dir", file=sys.stderr)
        return 2
    results = []
    for fault in chosen:
        if not args.json:
            print(f"  {fault.name}: {fault.description} ...", file=sys.stderr, flush=True)
        results.append(run_fault(fault, runs_dir))
    if args.json:
        print(json.dumps([r.row() for r in results], indent=2))
    else:
        print(format_table(results))
        for r in results:
            for note in r.notes:
                print(f"  {r.fault.name}: {note}")
        print(f"runs in {runs_dir}")
    return 0 if all(r.ok for r in results) else 3


def add_commands(sub) -> None:
    """Register ``quad faults`` on ``quad``'s subparsers."""
    p = sub.add_parser("faults", help="run the fault-injection suite and print a table of outcomes")
    p.add_argument("action", nargs="?", choices=("run", "inject"), default="run",
                   help="run (default): the suite; inject RUN_DIR: publish the bad messages into a running graph")
    p.add_argument("run", nargs="?", default=None, help=argparse.SUPPRESS)
    p.add_argument("--only", action="append", default=[], metavar="FAULT",
                   help=f"run only this fault (repeatable): {', '.join(BY_NAME)}")
    p.add_argument("--runs-dir", default=None, help="where the fault runs go (default: a new temporary directory)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(handler=cmd_faults)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="quad_bringup.faults")
    add_commands(parser.add_subparsers(dest="command", required=False))
    args = parser.parse_args(["faults", *(argv if argv is not None else sys.argv[1:])])
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
