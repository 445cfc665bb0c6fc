#!/usr/bin/env python3
"""Benchmarks of the in-process simulator (run by ``make bench``). Prints figures; asserts nothing.

(a) one paper-scenario run (15 s) in-process on the scalar path at the configured rates: wall time and
    real-time factor, best of ``--repeats``; target >= 20x real time. When the target is missed (or with
    ``--profile``) one run is profiled with cProfile and the hotspots are printed.
(b) a Monte Carlo batch of the paper scenario (quad_studies.batch, ``BatchSpec.paper_monte_carlo``:
    disturbance amplitude x [0.5, 1.5], frequency [0.4, 1.6] rad/s, random phase; mass and inertia
    +-30 %): wall time (target <= 120 s for 1000 runs), runs/s, success rate and error statistics.
    ``--quick`` shrinks it to a smoke-sized batch.
(c) the process's peak resident set size (resource.getrusage).

A/B mode (``--baseline SRC``): instead of (a)-(c), alternate runs of another source tree (SRC: a checkout
with ``src/quad_*``, e.g. ``git archive main | tar -x -C SRC``, run with this venv and PYTHONPATH pointing at
its packages) with runs of this tree, each in a process of its own, ``--pairs`` times: the batch of (b)
(``--size`` members x ``--duration`` s of the paper scenario; with ``--processes N`` this tree's batch once
more on N worker processes) and one scalar run of (a). It prints each
run's wall and CPU time, the load average before it, the ratios baseline / this of each pair and their
medians, and this tree's figures against the targets (batch of 1000 x 15 s <= 10 s wall; scalar >= 50x
real time). On a shared machine only back-to-back ratios (and CPU times) mean something.

    .venv/bin/python scripts/bench.py --baseline /tmp/main-src --pairs 3

The machine is shared and noisy: figures vary from run to run; compare best-of figures, not single runs.
CPU times (time.process_time) are printed beside wall times: when other processes compete for the cores
the wall time grows but the CPU time does not, so their ratio shows how loaded the machine was.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import platform
import pstats
import resource
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

try:
    import quad_bringup  # noqa: F401
except ImportError:  # not run from the project venv: use the source tree
    sys.path[:0] = [str(p) for p in sorted((REPO / "src").glob("*/")) if (p / "setup.py").is_file()]

import numpy as np  # noqa: E402

from quad_bringup.graph_config import load_run_config  # noqa: E402
from quad_bringup.simulator import simulate  # noqa: E402
from quad_studies.batch import BatchSpec, simulate_batch  # noqa: E402

RTF_TARGET = 20.0
BATCH_TARGET_S = 120.0
BATCH_TARGET_SIZE = 1000
# The targets of issue 11 (A/B mode): 1000 members x 15 s of the paper scenario, and one scalar run.
AB_BATCH_TARGET_S = 10.0
AB_RTF_TARGET = 50.0

# One measurement in a process of its own, of whichever tree PYTHONPATH (or the venv) provides; it prints
# one JSON line. Only the public API both trees share: load_run_config, simulate, simulate_batch.
_CHILD = """
import json, os, sys, time
from quad_studies.batch import BatchSpec, simulate_batch
from quad_bringup.graph_config import load_run_config
from quad_bringup.simulator import simulate
import inspect
kind, size, duration, processes = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
options = {"processes": processes} if processes > 1 else {}
if options and "processes" not in inspect.signature(simulate_batch).parameters:
    sys.exit("this tree's simulate_batch has no processes option")
config = load_run_config("paper", [f"plant.duration_s={duration}"])
load = os.getloadavg()[0]
import resource
def used():  # CPU seconds of this process and its (joined) worker processes
    return time.process_time() + resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
cpu, wall = used(), time.perf_counter()
if kind == "batch":
    result = simulate_batch(config, BatchSpec.paper_monte_carlo(), size=size, seed=0, **options)
    extra = {"completed": int(result.n_completed)}
else:
    result = simulate(config)
    extra = {"status": result.status}
print(json.dumps({"wall": time.perf_counter() - wall, "cpu": used() - cpu, "load": load, **extra}))
"""


def machine() -> str:
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = os.cpu_count()
    coretype = os.environ.get("OPENBLAS_CORETYPE")
    return "\n".join([
        f"machine: {platform.machine()} {platform.processor() or ''}".rstrip(),
        f"nproc: {affinity} (os.cpu_count {os.cpu_count()}), load average {os.getloadavg()[0]:.2f}",
        f"python {platform.python_version()}, numpy {np.__version__}",
        f"OPENBLAS_CORETYPE: {'set to ' + repr(coretype) if coretype is not None else 'not set'}",
    ])


def hotspots(config, top: int = 20) -> str:
    """cProfile of one scalar run: the functions with the most own time, and time per source file."""
    profiler = cProfile.Profile()
    profiler.enable()
    simulate(config)
    profiler.disable()
    out = io.StringIO()
    stats = pstats.Stats(profiler, stream=out)
    total = sum(v[2] for v in stats.stats.values())  # total own time
    per_file: dict[str, float] = {}
    for (filename, _, _), (_, _, tottime, _, _) in stats.stats.items():
        name = Path(filename).name if filename.startswith(("/", ".")) else filename
        per_file[name] = per_file.get(name, 0.0) + tottime
    lines = [f"profiled run: {total:.2f} s of own time (profiling overhead included)", "own time per file:"]
    for name, t in sorted(per_file.items(), key=lambda kv: -kv[1])[:12]:
        lines.append(f"  {100.0 * t / total:5.1f} %  {t:7.3f} s  {name}")
    stats.sort_stats("tottime").print_stats(top)
    lines.append(f"top {top} functions by own time:")
    lines.extend("  " + line for line in out.getvalue().splitlines() if line.strip()
                 and not line.lstrip().startswith(("Ordered by", "List reduced")))
    return "\n".join(lines)


def bench_single(config, repeats: int) -> tuple[float, float, float]:
    """Best wall time, its real-time factor, and the best CPU time of the process (less sensitive to
    other load on a shared machine than the wall time)."""
    walls, cpus = [], []
    duration = config.node("plant")["duration_s"]
    for i in range(repeats):
        start, cpu_start = time.perf_counter(), time.process_time()
        result = simulate(config)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        walls.append(wall)
        cpus.append(cpu)
        print(f"  run {i + 1}: {wall:.3f} s wall, {cpu:.3f} s CPU ({result.ticks} ticks, {result.status}), "
              f"{duration / wall:.1f}x real time")
    best = min(walls)
    return best, duration / best, min(cpus)


def run_child(kind: str, size: int, duration: float, source: Path | None, processes: int = 1) -> dict:
    """One measurement (``kind`` batch or single) in a fresh process, of this tree or of ``source``."""
    import json
    import subprocess

    env = dict(os.environ)
    if source is not None:
        packages = sorted(str(p) for p in (source / "src").glob("quad_*") if (p / "setup.py").is_file())
        env["PYTHONPATH"] = ":".join(packages + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    proc = subprocess.run([sys.executable, "-c", _CHILD, kind, str(size), str(duration), str(processes)], env=env,
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{kind} run of {source or 'this tree'} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def batch_figures(kind: str, runs: list[dict], scaled: float) -> None:
    """This tree's best batch figures against the target (scaled to 1000 x 15 s when the runs were smaller)."""
    best_wall, best_cpu = min(r["wall"] for r in runs), min(r["cpu"] for r in runs)
    print(f"this tree, {kind}: best wall {best_wall:.2f} s, best CPU {best_cpu:.2f} s"
          + (f" (x {scaled:g} for 1000 x 15 s: {best_wall * scaled:.1f} s wall, {best_cpu * scaled:.1f} s CPU)"
             if scaled != 1.0 else "")
          + f"; target <= {AB_BATCH_TARGET_S:g} s wall for 1000 x 15 s: "
          + ("met" if best_wall * scaled <= AB_BATCH_TARGET_S else "NOT met"))


def compare(baseline: Path, pairs: int, size: int, duration: float, processes: int) -> int:
    """A/B mode: alternate the baseline tree's runs with this tree's (see the module docstring)."""
    import statistics

    if not (baseline / "src").is_dir():
        print(f"--baseline {baseline}: no src/ directory there", file=sys.stderr)
        return 2
    print(f"# A/B: baseline {baseline} vs this tree ({REPO}), {pairs} pairs")
    print(machine())
    ratios = {"batch": {"wall": [], "cpu": []}, "single": {"wall": [], "cpu": []}}
    ours = {"batch": [], "single": []}
    for pair in range(pairs):
        for kind, n, d in (("batch", size, duration), ("single", 1, 15.0)):
            # Alternate which tree goes first, so a load that rises or falls over the pair favours neither.
            order = (("baseline", baseline), ("this", None))
            if pair % 2:
                order = order[::-1]
            runs = {label: run_child(kind, n, d, src) for label, src in order}
            labels = ["baseline", "this"]
            if kind == "batch" and processes > 1:  # this tree's batch once more, on several processes
                labels.append(f"this x{processes}")
                runs[labels[-1]] = run_child(kind, n, d, None, processes)
                ratios.setdefault("batch_processes", {"wall": [], "cpu": []})
                for key in ("wall", "cpu"):
                    ratios["batch_processes"][key].append(runs["baseline"][key] / runs[labels[-1]][key])
                ours.setdefault("batch_processes", []).append(runs[labels[-1]])
            what = f"{n} x {d:g} s batch" if kind == "batch" else "scalar 15 s"
            for label in labels:
                r = runs[label]
                rtf = f", {15.0 / r['wall']:.1f}x real time" if kind == "single" else ""
                print(f"pair {pair + 1} {what:>18} {label:>8}: wall {r['wall']:7.2f} s, CPU {r['cpu']:7.2f} s{rtf} "
                      f"(load {r['load']:.1f})", flush=True)
            for key in ("wall", "cpu"):
                ratios[kind][key].append(runs["baseline"][key] / runs["this"][key])
            ours[kind].append(runs["this"])
    print()
    for kind in ratios:
        print(f"{kind}: baseline / this, median of {pairs}: wall {statistics.median(ratios[kind]['wall']):.2f}x "
              f"(range {min(ratios[kind]['wall']):.2f}-{max(ratios[kind]['wall']):.2f}), CPU "
              f"{statistics.median(ratios[kind]['cpu']):.2f}x (range {min(ratios[kind]['cpu']):.2f}-"
              f"{max(ratios[kind]['cpu']):.2f})")
    scaled = (BATCH_TARGET_SIZE / size) * (15.0 / duration)
    for kind in [k for k in ("batch", "batch_processes") if k in ours]:
        batch_figures(kind, ours[kind], scaled)
    best_single = min(r["wall"] for r in ours["single"])
    best_single_cpu = min(r["cpu"] for r in ours["single"])
    print(f"this tree, scalar: best {15.0 / best_single:.1f}x real time (CPU: {15.0 / best_single_cpu:.1f}x); target "
          f">= {AB_RTF_TARGET:g}x: {'met' if 15.0 / best_single >= AB_RTF_TARGET else 'NOT met'} (on CPU time: "
          f"{'met' if 15.0 / best_single_cpu >= AB_RTF_TARGET else 'NOT met'})")
    print(f"load average now {os.getloadavg()[0]:.2f}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke-sized Monte Carlo batch (b)")
    parser.add_argument("--size", type=int, default=None, help=f"batch size of (b) (default {BATCH_TARGET_SIZE}, "
                        "32 with --quick)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the Monte Carlo batch")
    parser.add_argument("--repeats", type=int, default=3, help="runs of (a); the best counts")
    parser.add_argument("--profile", action="store_true", help="profile (a) even when the target is met")
    parser.add_argument("--baseline", type=Path, default=None, metavar="SRC",
                        help="A/B mode: alternate runs of the source tree SRC with runs of this tree (see above)")
    parser.add_argument("--pairs", type=int, default=3, help="A/B mode: number of pairs")
    parser.add_argument("--processes", type=int, default=1,
                        help="A/B mode: also fly this tree's batch on this many processes (simulate_batch(processes=))")
    parser.add_argument("--duration", type=float, default=15.0, help="A/B mode: simulated seconds of the batch")
    args = parser.parse_args(argv)
    if args.baseline is not None:
        return compare(args.baseline, args.pairs, args.size or BATCH_TARGET_SIZE, args.duration, args.processes)
    size = args.size if args.size is not None else (32 if args.quick else BATCH_TARGET_SIZE)

    print("# quadrotor simulator benchmark")
    print(machine())
    config = load_run_config("paper")
    plant = config.node("plant")
    print(f"scenario: paper, {plant['duration_s']:g} s, inner {plant['timing.inner_rate_hz']:g} Hz, "
          f"outer {plant['timing.outer_rate_hz']:g} Hz, {plant['physics_substeps']} RK4 substep(s) per tick")

    print(f"\n## (a) single run, scalar path, best of {args.repeats}")
    best, rtf, cpu = bench_single(config, args.repeats)
    met = rtf >= RTF_TARGET
    print(f"best: {best:.3f} s wall, {rtf:.1f}x real time (target >= {RTF_TARGET:g}x: "
          f"{'met' if met else 'NOT met'}); best CPU time {cpu:.3f} s = "
          f"{plant['duration_s'] / cpu:.1f}x real time per CPU second")
    if not met or args.profile:
        print("\nhotspots" + ("" if met else " (target missed)") + ":")
        print(hotspots(config))

    print(f"\n## (b) Monte Carlo batch: {size} runs, seed {args.seed}")
    spec = BatchSpec.paper_monte_carlo()
    print(f"spec: {spec}")
    cpu_start = time.process_time()
    result = simulate_batch(config, spec, size=size, seed=args.seed)
    batch_cpu = time.process_time() - cpu_start
    verdict = ""
    if size == BATCH_TARGET_SIZE:
        verdict = f" (target <= {BATCH_TARGET_S:g} s: {'met' if result.wall_time_s <= BATCH_TARGET_S else 'NOT met'})"
    elif size:
        scaled = result.wall_time_s * BATCH_TARGET_SIZE / size
        verdict = (f" (x {BATCH_TARGET_SIZE}/{size} = {scaled:.0f} s: an upper estimate for {BATCH_TARGET_SIZE} runs, "
                   "a small batch pays NumPy's per-call overhead on fewer runs)")
    print(f"wall: {result.wall_time_s:.2f} s{verdict}; CPU time {batch_cpu:.2f} s")
    print(f"runs/s: {result.runs_per_s:.1f} ({1e3 * result.wall_time_s / size:.1f} ms per run, "
          f"{1e3 * result.wall_time_s / max(result.ticks, 1):.2f} ms per batch tick)")
    print(f"success rate: {100.0 * result.success_rate:.1f} % ({result.n_completed}/{size})"
          + (f", failures {result.failure_counts()}" if result.n_failed else ""))
    if result.n_failed:
        failed = ~result.completed
        times = result.failure_time_s[failed]
        print(f"failure times [s]: min {np.min(times):.2f}, median {np.median(times):.2f}; failed members: "
              f"{np.flatnonzero(failed)[:20].tolist()}{' ...' if result.n_failed > 20 else ''}")
    print(f"tracking error over t >= {result.settle_s:g} s of the completed runs [m, rad]:")
    print(result.summary_table())

    print("\n## (c) memory")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    print(f"peak RSS: {rss / 1024.0:.1f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
