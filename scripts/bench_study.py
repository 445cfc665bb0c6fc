#!/usr/bin/env python3
"""The study engine's cost per task against the work of one member (what quad_studies.study's chunking is
based on). In one run, on one LocalCluster:

(a) per-task overhead: ``--tasks`` chunks of one job that do nothing (study.sleep_probe, 0 s), wall / tasks;
(b) one member's work: a 15 s paper-scenario member flown by member_study.fly_members in this process;
(c) the same study of ``--members`` 15 s members with one job per task and with ``--chunk`` jobs per task,
    alternated ``--pairs`` times (A/B back to back: the machine is shared).

Prints figures, asserts nothing.

    .venv/bin/python scripts/bench_study.py [--workers 2] [--tasks 200] [--members 16] [--pairs 2]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
try:
    import quad_bringup  # noqa: F401
except ImportError:  # not run from the project venv: use the source tree
    sys.path[:0] = [str(p) for p in sorted((REPO / "src").glob("*/")) if (p / "setup.py").is_file()]

from quad_bringup.distribution import load_distribution  # noqa: E402
from quad_studies.member_study import fly_members, plan  # noqa: E402
from quad_studies.study import DaskEngine, InProcessEngine, Job, sleep_probe  # noqa: E402

DIST = "distribution:\n  scenario: paper\n  seed: 0\n  mass_scale: [0.9, 1.1]\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--tasks", type=int, default=200)
    parser.add_argument("--members", type=int, default=16)
    parser.add_argument("--pairs", type=int, default=2)
    parser.add_argument("--chunk", type=int, default=8, help="jobs per task of the B arm of (c)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "dist.yaml"
        path.write_text(DIST)
        dist = load_distribution(path)
        context, items = plan(dist, ["proposed"], list(range(args.members)), None)
        start = time.perf_counter()
        InProcessEngine().map(fly_members, context, items[:1])
        member_s = time.perf_counter() - start
        print(f"(b) one 15 s member in this process: {member_s:.3f} s")
        engine = DaskEngine(workers=args.workers)
        try:
            probes = [(Job(i, "probe"), None) for i in range(args.tasks)]
            engine.map(sleep_probe, {}, probes[:8], 1)  # warm up
            start = time.perf_counter()
            engine.map(sleep_probe, {}, probes, 1)
            per_task = (time.perf_counter() - start) / args.tasks
            print(f"(a) {args.tasks} empty tasks on {engine.name}: {1e3 * per_task:.1f} ms per task "
                  f"(throughput; {100 * per_task / member_s:.1f} % of one member)")
            for pair in range(args.pairs):
                for size in (1, args.chunk):
                    start = time.perf_counter()
                    engine.map(fly_members, context, items, size)
                    wall = time.perf_counter() - start
                    print(f"(c) pair {pair}: {len(items)} members, {size} per task: {wall:.2f} s "
                          f"({len(items) / wall:.2f} members/s)")
        finally:
            engine.close()
    print(f"load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
