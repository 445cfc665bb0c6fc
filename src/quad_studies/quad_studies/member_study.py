"""``quad study run``: fly members of a scenario distribution with one or more schemes on the study engine
(quad_studies.study) and summarise them: success rate and RMSE percentiles per axis.

    quad study run DIST --scheme S [S ...] --members N [--first M] [--scheduler local|tcp://HOST:PORT |
                   --in-process] [--workers W] [--chunk C] [--duration S] [--json FILE] [--quiet]

Each job is one member flown with one scheme on the in-process oracle (quad_bringup.simulator.simulate,
the run ``quad run --in-process --scenario DIST --member N --scheme S`` makes), its metrics those of
quad_common.metrics.compute_metrics. Every member is built and validated here before any job starts
(a member the vehicle cannot fly stops the study before it begins, naming the member); the workers
rebuild each from the same layer. The tuner and the held-out comparison run their own evaluation
function (quad_studies.member_eval.fly_and_measure) on the same engine.

Exit codes: 0 the study completed; 2 bad input or an unreachable scheduler (nothing run); 3 the study did
not complete (a task failed, no worker left, Ctrl-C): nothing is reported.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from quad_bringup.graph_config import SCHEMES, load_run_config, with_layer
from quad_common.metrics import TRACKED_AXES
from quad_common.params import ParameterError
from quad_studies.study import LOCAL, Job, StudyError, open_engine

AXES = tuple(TRACKED_AXES)
PERCENTILES = (50, 95)


def fly_members(context: dict, chunk) -> dict:
    """The study engine's evaluation function: ``context`` maps a variant (scheme) to its base RunConfig,
    each item's payload is the member's ParameterLayer. Returns {job: outcome}."""
    from quad_bringup.simulator import simulate
    from quad_common.metrics import compute_metrics

    out = {}
    for job, layer in chunk:
        result = simulate(with_layer(context[job.variant], layer))
        tracking = compute_metrics(result.log)["tracking"]
        out[job] = {"status": result.status, "end_time_s": result.end_time,
                    "rmse": {a: tracking[a]["rmse"] for a in AXES}}
    return out


def plan(dist, schemes, members, duration: float | None):
    """(context, items) of a study: the base configuration per scheme, and every (job, member layer),
    each member validated on the base scenario first."""
    overrides = [f"plant.duration_s={duration!r}"] if duration is not None else []
    context = {s: load_run_config(dist.scenario, overrides, scheme=s) for s in schemes}
    layers = {}
    for m in members:
        layers[m] = dist.member_layer(m)
        with_layer(context[schemes[0]], layers[m])  # a member the vehicle cannot fly stops the study here
    return context, [(Job(m, s), layers[m]) for s in schemes for m in members]


def summarise(results: dict, schemes, members) -> dict:
    """Per scheme: completed count, success rate, failures per status, and RMSE percentiles per axis over
    the completed members (NaN when none completed)."""
    out = {}
    for s in schemes:
        outcomes = [results[Job(m, s)] for m in members]
        ok = [o for o in outcomes if o["status"] == "completed"]
        failures: dict[str, int] = {}
        for o in outcomes:
            if o["status"] != "completed":
                failures[o["status"]] = failures.get(o["status"], 0) + 1
        rmse = {}
        for a in AXES:
            values = np.array([o["rmse"][a] for o in ok], dtype=float)
            values = values[np.isfinite(values)]
            rmse[a] = ({f"p{p}": float(v) for p, v in zip(PERCENTILES, np.percentile(values, PERCENTILES))}
                       if values.size else dict.fromkeys((f"p{p}" for p in PERCENTILES), math.nan))
        out[s] = {"members": len(outcomes), "completed": len(ok), "success_rate": len(ok) / len(outcomes),
                  "failures": dict(sorted(failures.items())), "rmse": rmse}
    return out


def summary_table(summary: dict) -> str:
    from quad_studies.results_doc import markdown_table

    header = ["scheme", "completed", "failures"] + [f"{a} p{p}" for a in AXES for p in PERCENTILES]
    rows = []
    for s, v in summary.items():
        cells = [f"{v['rmse'][a][f'p{p}']:.3g}" for a in AXES for p in PERCENTILES]
        rows.append([s, f"{v['completed']}/{v['members']} ({100 * v['success_rate']:.0f} %)",
                     ", ".join(f"{k}: {n}" for k, n in v["failures"].items()) or "-", *cells])
    return markdown_table(header, rows)


def _finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    return value


def map_for_command(command: str, scheduler, workers, evaluate, context, items, chunk_size, *, quiet: bool,
                    connect_timeout: float = 10.0, progress=None, what: str = "jobs"):
    """``engine.map`` for a command: (results, engine name, wall time [s], 0), or (None, name, wall, exit
    code) after one line on stderr: 2 for an unreachable scheduler, 3 for a study that did not complete
    (a task failed, no worker left, Ctrl-C): nothing of it is reported."""
    started = time.monotonic()
    name = "-"
    try:
        with open_engine(scheduler, workers, connect_timeout_s=connect_timeout) as engine:
            name = engine.name
            if not quiet:
                print(f"{command}: {what} on {engine.name}", file=sys.stderr)
            results = engine.map(evaluate, context, items, chunk_size, progress)
    except StudyError as err:
        print(f"\nquad: error: {err}", file=sys.stderr)
        return None, name, time.monotonic() - started, 2 if "cannot reach the Dask scheduler" in str(err) else 3
    except KeyboardInterrupt:
        print(f"\n{command}: interrupted; nothing reported", file=sys.stderr)
        return None, name, time.monotonic() - started, 3
    return results, name, time.monotonic() - started, 0


def cmd_study(args) -> int:
    from quad_bringup.distribution import load_distribution
    from quad_studies.results_doc import write_atomically

    try:
        if args.members < 1 or args.first < 0:
            raise ParameterError("--members", "--members must be >= 1 and --first >= 0")
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise ParameterError("--duration", f"must be a positive number of seconds, got {args.duration!r}")
        if args.chunk is not None and args.chunk < 1:
            raise ParameterError("--chunk", f"must be >= 1, got {args.chunk!r}")
        schemes = list(dict.fromkeys(args.scheme))
        dist = load_distribution(args.distribution)
        members = list(range(args.first, args.first + args.members))
        context, items = plan(dist, schemes, members, args.duration)
    except ParameterError as err:
        print(f"quad: error: {err}", file=sys.stderr)
        return 2

    def progress(done, total):
        if not args.quiet:
            print(f"\r  {done}/{total} jobs", end="", file=sys.stderr, flush=True)

    scheduler = None if args.in_process else args.scheduler
    results, engine_name, wall, code = map_for_command(
        "quad study", scheduler, args.workers, fly_members, context, items, args.chunk, quiet=args.quiet,
        connect_timeout=args.connect_timeout, progress=progress, what=f"{len(items)} jobs")
    if results is None:
        return code
    if not args.quiet:
        print(file=sys.stderr)
    summary = summarise(results, schemes, members)
    print(f"{dist.source}: members {members[0]}..{members[-1]}, seed {dist.seed}; {len(items)} jobs in {wall:.1f} s "
          f"({len(items) / wall:.2f} jobs/s) on {engine_name}")
    print(summary_table(summary))
    if args.json:
        write_atomically(Path(args.json), json.dumps(_finite_or_none({
            "distribution": dist.source, "seed": dist.seed, "members": members, "schemes": schemes,
            "duration_s": args.duration, "engine": engine_name, "wall_time_s": wall, "summary": summary,
            "results": {f"{j.variant}/{j.member}": results[j] for j in sorted(results)}}), indent=2) + "\n")
    return 0


def add_commands(subparsers) -> None:
    """Register ``study`` on ``quad``'s subparsers."""
    p = subparsers.add_parser("study", help="fly members of a scenario distribution on Dask (or in-process)")
    sub = p.add_subparsers(dest="action", required=True)
    run = sub.add_parser("run", help="fly members with schemes; print success rate and RMSE percentiles")
    run.add_argument("distribution", help="the distribution YAML file")
    run.add_argument("--scheme", nargs="+", required=True, choices=list(SCHEMES), metavar="SCHEME",
                     help=f"schemes to fly ({', '.join(SCHEMES)})")
    run.add_argument("--members", type=int, required=True, help="how many members")
    run.add_argument("--first", type=int, default=0, help="the first member (default 0)")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=LOCAL, metavar="ADDR",
                       help="'local' (a LocalCluster, the default) or a scheduler's address, tcp://HOST:PORT")
    where.add_argument("--in-process", action="store_true", help="no Dask: every job in this process")
    run.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores, at most 4)")
    run.add_argument("--chunk", type=int, default=None, help="jobs per task (default: up to 8, at least 16 tasks)")
    run.add_argument("--duration", type=float, default=None, help="override the scenario's duration [s]")
    run.add_argument("--connect-timeout", type=float, default=10.0, help="seconds to reach the scheduler")
    run.add_argument("--json", default=None, metavar="FILE", help="write the summary and every member's outcome")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(handler=cmd_study)
