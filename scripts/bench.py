#!/usr/bin/env python3
"""Benchmarks of the in-process simulator (run by ``make bench``). Prints figures; asserts nothing.

(a) one paper-scenario run (15 s) in-process on the scalar path at the configured rates: wall time and
    real-time factor, best of ``--repeats``; target >= 20x real time. When the target is missed (or with
    ``--profile``) one run is profiled with cProfile and the hotspots are printed.
(b) a Monte Carlo batch of the paper scenario (quad_bringup.batch, ``BatchSpec.paper_monte_carlo``:
    disturbance amplitude x [0.5, 1.5], frequency [0.4, 1.6] rad/s, random phase; mass and inertia
    +-30 %): wall time (target <= 120 s for 1000 runs), runs/s, success rate and error statistics.
    ``--quick`` shrinks it to a smoke-sized batch.
(c) the process's peak resident set size (resource.getrusage).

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

from quad_bringup.batch import BatchSpec, simulate_batch  # noqa: E402
from quad_bringup.graph_config import load_run_config  # noqa: E402
from quad_bringup.simulator import simulate  # noqa: E402

RTF_TARGET = 20.0
BATCH_TARGET_S = 120.0
BATCH_TARGET_SIZE = 1000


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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke-sized Monte Carlo batch (b)")
    parser.add_argument("--size", type=int, default=None, help=f"batch size of (b) (default {BATCH_TARGET_SIZE}, "
                        "32 with --quick)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the Monte Carlo batch")
    parser.add_argument("--repeats", type=int, default=3, help="runs of (a); the best counts")
    parser.add_argument("--profile", action="store_true", help="profile (a) even when the target is met")
    args = parser.parse_args(argv)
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
