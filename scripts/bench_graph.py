#!/usr/bin/env python3
"""Benchmarks of the DDS node graph (``quad run``), in one session so the ratios are comparable.
Prints figures; asserts nothing.

(a) the paper scenario (``--duration``, default 15 s) through the full graph in lockstep, in every process
    layout (``--layouts``, default per-node, loops, vehicle, composed: quad_bringup.layouts), at 500 Hz and
    at 1 kHz inner rate (``--skip-1khz`` skips it): the real-time factor of the tick phase (simulated time /
    the plant summary's ``run_wall_time_s``), ticks/s, the CPU per tick and the wall time including start-up;
(b) beside each, right after it: a bare DDS chain with the hops of the graph's critical path and nothing
    else: per tick plant -> observer -> attitude -> plant, and every ``outer_every`` ticks plant -> reference
    -> altitude/position -> attitude; the graph's message types and QoS, trivial math, no recorder, its
    hop-nodes grouped into processes as the layout groups the graph's (``bench_chain.CHAIN_LAYOUTS``; per-node: one
    process per hop-node), each process one EventsExecutor. Its ticks/s is the floor the transport and
    executor set; graph ticks/s / chain ticks/s is how close the graph gets to it;
(c) ``--realtime-s S``: each layout flown in real time at 500/100 Hz (``--realtime-1khz``: also 1 kHz) for S
    seconds, and (``--realtime-priority N``) again at SCHED_FIFO priority N: the deadline misses
    (metrics.json ``deadlines``: ticks over 1 ms late, worst and p99 lateness) and the longest command gap;
(d) ``--hosts-pairs N`` (root): layout ``vehicle`` on one host and split over two network namespaces joined by
    a veth pair (quad_bringup.hosts), alternating: the RTF of each and their ratio;
(e) total resident memory of the graph's processes: the sum of VmRSS (/proc/<pid>/status) over the
    run's processes, sampled in the middle of the tick phase;
(f) the live bridge: the same run without and with ``--live`` and one connected client (a process of its own,
    subscribed to the topics of the shipped Foxglove layout), in alternating pairs (``--live-pairs``): the
    real-time factor of each, and the live latency, the wall time from the plant's publish of an
    /quad/odom_outer message (its DDS source timestamp, seen by a best-effort probe in the client's
    process that subscribes once the plant ticks) to the client's receipt of it over the WebSocket.

The CPU column is the CPU time the run's child processes used (getrusage RUSAGE_CHILDREN), per tick:
on a shared, noisy machine wall times move with the load and CPU times much less.

    .venv/bin/python scripts/bench_graph.py [--duration 15] [--skip-1khz] [--layouts per-node,loops] \
        [--realtime-s 60 [--realtime-priority 20]] [--hosts-pairs 2] [--live-pairs 3] [--live-only]

A/B mode (``--baseline SRC``): instead of (a)-(f), alternate graph runs (a) of another source tree (SRC:
a checkout with ``src/quad_*``, e.g. ``git archive <commit> | tar -x -C SRC``, run with this venv and
PYTHONPATH pointing at its packages) with runs of this tree, ``--pairs`` times, this tree once with its
defaults and once with ``--set`` overrides (``--variant``, e.g. sensor noise on), and print each run's
real-time factor and the ratios to the baseline of the same pair: on a shared machine only back-to-back
ratios mean something.

    .venv/bin/python scripts/bench_graph.py --baseline /tmp/main-src --pairs 3 --variant noise \
        --set plant.noise.odometry.position_std_m=[0.002,0.002,0.002] ...
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
VENV = REPO / ".venv"

try:
    import quad_bringup  # noqa: F401
except ImportError:  # not run from the project venv: use the source tree
    sys.path[:0] = [str(p) for p in sorted((REPO / "src").glob("*/")) if (p / "setup.py").is_file()]

# ament_index (package share dirs) lives in the venv prefix, as scripts/quad sets up.
if str(VENV) not in os.environ.get("AMENT_PREFIX_PATH", "").split(":"):
    os.environ["AMENT_PREFIX_PATH"] = ":".join(p for p in (str(VENV), os.environ.get("AMENT_PREFIX_PATH")) if p)

from bench_chain import run_chain  # noqa: E402 (after the path set-up above)

# --------------------------------------------------------------------------------------------------
# Resident memory of the run's processes, sampled from a thread while the run goes on


def _children_of(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                stat = f.read()
        except OSError:
            continue
        rest = stat[stat.rfind(b")") + 2:].split()
        if len(rest) >= 2 and rest[0] != b"Z" and int(rest[1]) == pid:
            out.append(int(entry))
    return out


def _kib(path: str, key: str) -> int | None:
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _process_name(pid: int) -> str:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return str(pid)
    argv = [a.decode(errors="replace") for a in argv]
    if "-m" in argv:
        return argv[argv.index("-m") + 1].rsplit(".", 1)[-1]
    return Path(argv[0]).name


class RssSampler(threading.Thread):
    """Every ``period`` s: the VmRSS and Pss of each child process of this one."""

    def __init__(self, period: float = 0.25):
        super().__init__(daemon=True)
        self.period = period
        self.samples: list[tuple[float, dict[str, tuple[int, int]]]] = []  # (t, {name: (rss, pss) KiB})
        self._halt = threading.Event()

    def run(self) -> None:
        me = os.getpid()
        while not self._halt.wait(self.period):
            sample = {}
            for pid in _children_of(me):
                rss = _kib(f"/proc/{pid}/status", "VmRSS:")
                pss = _kib(f"/proc/{pid}/smaps_rollup", "Pss:")
                if rss is not None:
                    sample[f"{_process_name(pid)}[{pid}]"] = (rss, pss or 0)
            self.samples.append((time.monotonic(), sample))

    def stop(self) -> None:
        self._halt.set()
        self.join()

    def mid_tick_phase(self, tick_wall_s: float | None) -> dict[str, tuple[int, int]]:
        """The sample nearest the middle of the tick phase: it ends when the process count first drops
        from its maximum (the plant, or the container, exits) and lasts ``tick_wall_s``."""
        full = [(t, s) for t, s in self.samples if s]
        if not full:
            return {}
        most = max(len(s) for _, s in full)
        at_most = [(t, s) for t, s in full if len(s) == most]
        end = at_most[-1][0]
        mid = end - (tick_wall_s or 0.0) / 2
        return min(at_most, key=lambda ts: abs(ts[0] - mid))[1]


# --------------------------------------------------------------------------------------------------
# Graph runs through the CLI


def run_graph(label: str, runs_dir: Path, duration: float, extra: list[str]) -> dict:
    from quad_cli.cli import main

    run_id = label.replace(" ", "-")
    sampler = RssSampler()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    sampler.start()
    start = time.monotonic()
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", "--duration", str(duration), "--runs-dir", str(runs_dir), "--quiet", "--run-id", run_id,
                     *extra])
    outer_wall = time.monotonic() - start
    sampler.stop()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    metrics = json.loads((runs_dir / run_id / "metrics.json").read_text())
    rss = sampler.mid_tick_phase(metrics.get("run_wall_time_s"))
    return {
        "label": label, "code": code, "status": metrics.get("exit_status"), "lost": metrics.get("messages_lost"),
        "ticks": metrics.get("ticks") or 0, "tick_wall_s": metrics.get("run_wall_time_s"),
        "rtf": metrics.get("real_time_factor"), "wall_s": metrics.get("wall_time_s", outer_wall),
        "cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
        "rss_kib": sum(r for r, _ in rss.values()), "pss_kib": sum(p for _, p in rss.values()),
        "processes": rss,
        "lost_topics": {t: v for t, v in metrics.get("messages", {}).items() if v["published"] != v["recorded"]},
        "recorder_wall_s": (metrics.get("recorder") or {}).get("wall_time_s"),
        "deadlines": metrics.get("deadlines"), "command_gap_max_s": metrics.get("command_gap_max_s"),
    }


# --------------------------------------------------------------------------------------------------
# (f) The live bridge: a client of its own (this script with --live-client) against a run with --live


def live_client_main(url: str, run_dir: Path, out: Path) -> int:
    """Subscribe over the WebSocket to the layout's topics at once; once the plant ticks, also subscribe over
    DDS (best-effort, as the bridge does) to /quad/odom_outer for the source timestamps; write what was seen."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from quad_bringup.param_tool import join_run_domain
    from quad_common import cdr
    from quad_common.message_types import message_class
    from quad_common.topics import BY_NAME, ODOM_OUTER
    from quad_viz import layout
    from quad_viz.client import BackgroundClient

    topics = [t for t in layout.topic_types() if t in BY_NAME]
    client = BackgroundClient(url, topics).start()
    plant_log = run_dir / "logs" / "plant.log"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (plant_log.exists() and "started:" in plant_log.read_text()):
        time.sleep(0.02)
    join_run_domain(str(run_dir))
    rclpy.init(args=["live_probe"])
    node = rclpy.create_node("live_latency_probe", start_parameter_services=False)
    published: dict[int, int] = {}  # stamp -> the plant's source timestamp (wall clock, ns)
    # Polled, not spun: a reader that keeps the last 200 samples (2 s at 100 Hz), emptied every 0.1 s with
    # take_message as rclpy.wait_for_message takes, so the probe costs the machine next to nothing.
    reader = node.create_subscription(message_class(ODOM_OUTER.type_name), ODOM_OUTER.name, lambda _: None,
                                      QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, depth=200), raw=True)
    while not client.session.closed_by_server and client.session.error is None and time.monotonic() < deadline:
        while (taken := reader.handle.take_message(reader.msg_type, True)) is not None:
            data, info = taken
            published[cdr.stamp_ns(data)] = info["source_timestamp"]
        time.sleep(0.1)
    session = client.stop()
    node.destroy_node()
    rclpy.try_shutdown()
    latencies = [(m.wall_ns - published[m.log_time_ns]) * 1e-6 for m in session.of(ODOM_OUTER.name)
                 if m.log_time_ns in published]
    out.write_text(json.dumps({"latency_ms": latencies, "messages": len(session.messages),
                               "topics": topics, "error": session.error}))
    return 0


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_live(label: str, runs_dir: Path, duration: float) -> dict:
    """One run with --live and the client process; the run's figures plus the client's."""
    port = free_port()
    run_id = label.replace(" ", "-")
    out = runs_dir / f"{run_id}-client.json"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    client = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--live-client", f"ws://127.0.0.1:{port}",
                               "--run-dir", str(runs_dir / run_id), "--client-out", str(out)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        result = run_graph(label, runs_dir, duration, ["--live", "--live-port", str(port)])
        client.wait(timeout=60)
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    seen = json.loads(out.read_text()) if out.exists() else {"latency_ms": [], "messages": 0, "error": "no output"}
    # CPU of the run's processes, the bridge's and the client's (all children of this one, reaped by now).
    cpu_s = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return result | {"client": seen, "cpu_s": cpu_s}


# --------------------------------------------------------------------------------------------------


def _f(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def _tps(ticks: int, wall: float | None) -> float | None:
    return ticks / wall if wall else None


def print_layout_table(runs: list[dict]) -> None:
    print()
    print("| rate | layout | processes | status | RTF | ticks/s | CPU/tick [ms] | RSS total [MiB] | chain processes "
          "| chain ticks/s | chain CPU/tick [ms] | graph/chain |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        tps, chain = _tps(r["ticks"], r["tick_wall_s"]), r["chain"]
        chain_tps = _tps(chain["ticks"], chain["tick_wall_s"])
        status = r["status"] + ("" if r["lost"] == 0 else f", {r['lost']} lost")
        print(f"| {r['rate']} Hz | {r['key']} | {len(r['processes'])} | {status} | {_f(r['rtf'], '.2f')} "
              f"| {_f(tps, '.0f')} | {_f(1e3 * r['cpu_s'] / r['ticks'] if r['ticks'] else None, '.2f')} "
              f"| {r['rss_kib'] / 1024:.0f} | {chain.get('processes', '-')} | {_f(chain_tps, '.0f')} "
              f"| {_f(1e3 * chain['cpu_s'] / chain['ticks'] if chain['ticks'] else None, '.2f')} "
              f"| {_f(tps / chain_tps if tps and chain_tps else None, '.2f')} |")
    print()
    print("RTF: simulated time / tick-phase wall time (the plant summary's run_wall_time_s). chain: the bare DDS "
          "chain (the critical path's hops, trivial math, no recorder) with its hop-nodes grouped as the layout "
          "groups the graph (per-node: 6 processes), run right after the graph run it is compared with. "
          "RSS: sum over the run's processes, sampled mid tick phase. CPU: the run's child processes.")
    for r in runs:
        if r["lost_topics"]:
            print(f"  {r['key']} {r['rate']} Hz published != recorded: {r['lost_topics']}")


def print_realtime_table(runs: list[dict]) -> None:
    print()
    print("| real time | rate | status | ticks | misses (> 1 ms late) | worst lateness [ms] | p99 lateness [ms] "
          "| command gap max [ms] |")
    print("|---|---|---|---|---|---|---|---|")
    for r in runs:
        d = r.get("deadlines") or {}
        gap = r.get("command_gap_max_s")
        print(f"| {r['key']} | {r['rate']} Hz | {r['status']} | {r['ticks']} | {d.get('misses', '-')} "
              f"| {_f(d.get('max_lateness_s') and 1e3 * d['max_lateness_s'], '.2f')} "
              f"| {_f(d.get('p99_lateness_s') is not None and 1e3 * d['p99_lateness_s'] or 0.0, '.3f')} "
              f"| {_f(gap and 1e3 * gap, '.1f')} |")


def run_hosts_pairs(work: Path, duration: float, pairs: int) -> list[dict]:
    """Layout ``vehicle`` on one host and split over two network namespaces joined by a veth pair (plant and
    recorder on one, the controllers on the other), alternating, the order flipped every other pair."""
    from quad_bringup.hosts import hosts_layout_yaml, veth_namespaces
    from quad_bringup.layouts import PRESETS

    groups = {g: list(nodes) for g, nodes in PRESETS["vehicle"].items()}
    out = []
    with veth_namespaces(f"b{os.getpid() % 10000}", subnet=250) as hosts:
        layout = work / "two-hosts.yaml"
        layout.write_text(hosts_layout_yaml(hosts, groups, {"vehicle": ["vehicle"], "companion": ["controllers"]}))
        for i in range(pairs):
            pair = {}
            for variant in (("one", "two") if i % 2 == 0 else ("two", "one")):
                print(f"running hosts pair {i + 1}: {variant} host(s) ...", file=sys.stderr, flush=True)
                pair[variant] = run_graph(f"hosts-{i + 1}-{variant}", work, duration,
                                          ["--layout", "vehicle" if variant == "one" else str(layout)])
            out.append(pair)
    return out


def print_hosts_table(pairs: list[dict]) -> None:
    print()
    print("| pair | one host: status, RTF | two namespaces over veth: status, RTF | two / one |")
    print("|---|---|---|---|")
    for i, p in enumerate(pairs, 1):
        one, two = p["one"], p["two"]
        ratio = two["rtf"] / one["rtf"] if one["rtf"] and two["rtf"] else None
        print(f"| {i} | {one['status']}, {_f(one['rtf'], '.2f')} | {two['status']} ({two['lost']} lost), "
              f"{_f(two['rtf'], '.2f')} | {_f(ratio, '.2f')} |")


def print_live_table(pairs: list[dict]) -> None:
    import statistics

    print()
    print("| pair | RTF without --live | RTF with --live and a client | with / without | CPU/tick without [ms] "
          "| CPU/tick with [ms] | status (with) | client messages | latency median [ms] | latency p99 [ms] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    ratios, latencies = [], []
    for i, pair in enumerate(pairs, 1):
        without, with_live = pair["without"], pair["with"]
        ratio = with_live["rtf"] / without["rtf"] if with_live["rtf"] and without["rtf"] else None
        if ratio is not None:
            ratios.append(ratio)
        lat = sorted(with_live["client"]["latency_ms"])
        latencies += lat
        status = with_live["status"] + ("" if with_live["lost"] == 0 else f", {with_live['lost']} lost")
        cpu = [1e3 * r["cpu_s"] / r["ticks"] if r["ticks"] else None for r in (without, with_live)]
        print(f"| {i} | {_f(without['rtf'], '.3f')} | {_f(with_live['rtf'], '.3f')} | {_f(ratio, '.3f')} "
              f"| {_f(cpu[0], '.3f')} | {_f(cpu[1], '.3f')} | {status} "
              f"| {with_live['client']['messages']} | {_f(statistics.median(lat) if lat else None, '.2f')} "
              f"| {_f(lat[min(len(lat) - 1, int(0.99 * len(lat)))] if lat else None, '.2f')} |")
    latencies.sort()
    if ratios:
        print(f"RTF with / without --live: median {statistics.median(ratios):.3f}, lowest {min(ratios):.3f} over "
              f"{len(ratios)} pairs (target >= 0.90)")
    if latencies:
        print(f"live latency (plant publish -> client receipt, /quad/odom_outer, {len(latencies)} messages): median "
              f"{statistics.median(latencies):.2f} ms, p99 {latencies[int(0.99 * (len(latencies) - 1))]:.2f} ms, "
              f"max {latencies[-1]:.2f} ms")


def run_cli(label: str, runs_dir: Path, duration: float, extra: list[str], source: Path | None = None) -> dict:
    """A graph run (``quad run``) in a process of its own, of this tree or of the source tree ``source``."""
    import subprocess

    env = dict(os.environ)
    if source is not None:
        packages = sorted(str(p) for p in (source / "src").glob("quad_*") if (p / "setup.py").is_file())
        env["PYTHONPATH"] = ":".join(packages + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    run_id = label.replace(" ", "-")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    command = [sys.executable, "-m", "quad_cli.cli", "run", "--duration", str(duration), "--runs-dir",
               str(runs_dir), "--quiet", "--run-id", run_id, *extra]
    proc = subprocess.run(command, env=env, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        metrics = json.loads((runs_dir / run_id / "metrics.json").read_text())
    except (OSError, ValueError):
        print(f"{label}: no metrics.json (exit {proc.returncode})\n{proc.stderr[-2000:]}", file=sys.stderr)
        metrics = {}
    return {"label": label, "code": proc.returncode, "status": metrics.get("exit_status"),
            "lost": metrics.get("messages_lost"), "rtf": metrics.get("real_time_factor"), "ticks": metrics.get("ticks"),
            "cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
            "load": os.getloadavg()[0]}


def ab_main(args) -> int:
    """Alternate baseline / this tree / this tree with the variant's overrides, ``args.pairs`` times."""
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-graph-ab-"))
    work.mkdir(parents=True, exist_ok=True)
    variant = [a for o in args.set for a in ("--set", o)]
    print(f"nproc {len(os.sched_getaffinity(0))}, load average {os.getloadavg()[0]:.2f} at start; A/B of "
          f"{args.baseline} (baseline) against this tree, {args.duration:g} s simulated per run, {args.pairs} "
          f"rounds; variant {args.variant!r}: {' '.join(args.set) or '(none)'}")
    rows = []
    try:
        for i in range(args.pairs):
            for kind, extra, source in (("baseline", [], Path(args.baseline)), ("this tree", [], None),
                                        (args.variant, variant, None)):
                label = f"{i + 1} {kind}"
                print(f"running {label} ...", file=sys.stderr, flush=True)
                rows.append(run_cli(label, work, args.duration, extra, source) | {"round": i + 1, "kind": kind})
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    print()
    print("| round | run | status | RTF | CPU/tick [ms] | RTF / baseline of the round | load at end |")
    print("|---|---|---|---:|---:|---:|---:|")
    ratios: dict[str, list[float]] = {}
    for r in rows:
        base = next(b for b in rows if b["round"] == r["round"] and b["kind"] == "baseline")
        ratio = r["rtf"] / base["rtf"] if r["rtf"] and base["rtf"] else None
        if ratio is not None and r["kind"] != "baseline":
            ratios.setdefault(r["kind"], []).append(ratio)
        status = f"{r['status']}" + ("" if r["lost"] == 0 else f", {r['lost']} lost")
        print(f"| {r['round']} | {r['kind']} | {status} | {_f(r['rtf'], '.2f')} "
              f"| {_f(1e3 * r['cpu_s'] / r['ticks'] if r['ticks'] else None, '.2f')} | {_f(ratio, '.3f')} "
              f"| {r['load']:.1f} |")
    print()
    for kind, values in ratios.items():
        mean = sum(values) / len(values)
        print(f"{kind}: RTF / baseline = {', '.join(f'{v:.3f}' for v in values)} (mean {mean:.3f})")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0


def _live_pairs(work: Path, duration: float, pairs: int) -> list[dict]:
    """(f): pairs of runs without and with --live and a client."""
    live_pairs = []
    for i in range(max(pairs, 0)):
        # Alternating, and the order flipped every other pair: neither variant always runs first.
        order = ("without", "with") if i % 2 == 0 else ("with", "without")
        pair = {}
        for variant in order:
            print(f"running (f) pair {i + 1}: {variant} --live ...", file=sys.stderr, flush=True)
            label = f"live-{i + 1}-{variant}"
            pair[variant] = (run_live(label, work, duration) if variant == "with"
                             else run_graph(label, work, duration, []))
        live_pairs.append(pair)
    return live_pairs


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=15.0, help="simulated seconds per graph run (default 15)")
    parser.add_argument("--skip-1khz", action="store_true", help="skip the 1 kHz inner-rate runs")
    parser.add_argument("--layouts", default="per-node,loops,vehicle,composed",
                        help="process layouts to run, comma-separated (default: every shipped one)")
    parser.add_argument("--realtime-s", type=float, default=0.0,
                        help="also fly each layout in real time (500/100 Hz) for this long and report its deadline "
                             "misses (default 0: skip)")
    parser.add_argument("--realtime-1khz", action="store_true", help="the real-time runs at 1 kHz too")
    parser.add_argument("--realtime-priority", type=int, default=0, metavar="N",
                        help="each real-time run also with --priority N (SCHED_FIFO; root)")
    parser.add_argument("--hosts-pairs", type=int, default=0,
                        help="pairs of layout vehicle runs on one host and over two network namespaces joined by "
                             "a veth pair (root; default 0: skip)")
    parser.add_argument("--keep", metavar="DIR", default=None,
                        help="keep the run directories in DIR (default: a temporary directory, removed)")
    parser.add_argument("--live-pairs", type=int, default=3,
                        help="(f): pairs of runs without and with --live and a client (default 3; 0 skips)")
    parser.add_argument("--live-only", action="store_true", help="run only (f)")
    parser.add_argument("--baseline", metavar="SRC", default=None,
                        help="A/B mode: alternate runs of the source tree SRC with runs of this tree (see above)")
    parser.add_argument("--pairs", type=int, default=3, help="A/B mode: rounds (default 3)")
    parser.add_argument("--variant", default="variant", help="A/B mode: name of the runs with --set overrides")
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                        help="A/B mode: an override of the variant runs (repeatable)")
    parser.add_argument("--live-client", help=argparse.SUPPRESS)
    parser.add_argument("--run-dir", help=argparse.SUPPRESS)
    parser.add_argument("--client-out", help=argparse.SUPPRESS)
    return parser


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.live_client:
        return live_client_main(args.live_client, Path(args.run_dir), Path(args.client_out))
    if args.baseline:
        return ab_main(args)

    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-graph-"))
    work.mkdir(parents=True, exist_ok=True)
    print(f"nproc {len(os.sched_getaffinity(0))}, load average {os.getloadavg()[0]:.2f} at start; "
          f"paper scenario, {args.duration:g} s simulated per graph run; runs in {work}")
    try:
        runs, live_pairs = [], _live_pairs(work, args.duration, args.live_pairs)
        layouts = [] if args.live_only else args.layouts.split(",")
        rates = [r for r in (500, 1000) if not (r == 1000 and args.skip_1khz)]
        for rate in rates:
            outer_every = rate // 100
            for layout in layouts:
                extra = ["--layout", layout] + ([] if rate == 500 else ["--set", f"/**.timing.inner_rate_hz={rate}"])
                label = f"{layout} {rate} Hz"
                print(f"running {label} and its chain ...", file=sys.stderr, flush=True)
                run = run_graph(label, work, args.duration, extra)
                chain = run_chain(work, int(round(args.duration * rate)), outer_every, layout=layout)
                runs.append(run | {"key": layout, "rate": rate, "chain": chain})
        realtime = []
        priorities = [0] + ([args.realtime_priority] if args.realtime_priority else [])
        for layout in ([] if args.realtime_s <= 0 else layouts):
            for rate in ([500, 1000] if args.realtime_1khz else [500]):
                for priority in priorities:
                    extra = ["--realtime", "--layout", layout] + (
                        [] if rate == 500 else ["--set", f"/**.timing.inner_rate_hz={rate}"]) + (
                        ["--priority", str(priority)] if priority else [])
                    label = f"rt {layout} {rate} Hz" + (f" fifo {priority}" if priority else "")
                    print(f"running {label} for {args.realtime_s:g} s ...", file=sys.stderr, flush=True)
                    realtime.append(run_graph(label, work, args.realtime_s, extra)
                                    | {"key": layout + (f", SCHED_FIFO {priority}" if priority else ""), "rate": rate})
        hosts_pairs = run_hosts_pairs(work, args.duration, args.hosts_pairs) if args.hosts_pairs > 0 else []
        load_end = os.getloadavg()[0]
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)

    if runs:
        print_layout_table(runs)
    if realtime:
        print_realtime_table(realtime)
    if hosts_pairs:
        print_hosts_table(hosts_pairs)
    if live_pairs:
        print_live_table(live_pairs)
    print(f"load average {load_end:.2f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
