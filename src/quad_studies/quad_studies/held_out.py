"""``quad compare --distribution FILE --members N``: the held-out evaluation. Every scheme flies members
0..N-1 of a test distribution (one the tuner never saw) twice: with its shipped gains (Table 1 for the
proposed scheme, the paper-scenario tuning of docs/tuning.md for the baselines) and with the gains
``quad tune`` found on the training distribution (``<tuned>/<scheme>.yaml``, default the shipped
src/quad_bringup/tuned/).

    quad compare --distribution FILE --members N [--schemes S ...] [--tuned DIR] [--duration S]
                 [--scheduler local|tcp://HOST:PORT] [--workers W] [--out DIR] [--update-docs]

Members fly on the study engine with quad_studies.member_eval.fly_and_measure (batched per trajectory),
every variant on the same members. Per variant: the success rate (reached the end and tracked), the
share that reached the end, the tracking rate among those, p50 / p95 of the per-member RMSE of x, y, z
(over the members that reached the end), the medians of RMS and chattering of u2, u3, the mean time with
a rotor at a limit, and the mean of the tuner's objective J (quad_studies.tune.member_cost).

Writes ``<out>/held_out.md`` and ``<out>/held_out.json``; ``--update-docs`` rewrites the held-out section
of docs/results.md (between :data:`quad_studies.results_doc.HELD_OUT_MARKERS`). Exit codes: 0 done; 2 bad
input (nothing run); 3 the study did not complete (nothing reported).
"""

from __future__ import annotations

import datetime
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from quad_bringup.data_files import package_data_dir
from quad_bringup.graph_config import SCHEMES, load_run_config, parameter_file_layer
from quad_common.metrics import COMPLETED, FLOWN
from quad_common.params import ParameterError
from quad_studies.results_doc import (
    HELD_OUT_MARKERS,
    RESULTS_FILE,
    CompareError,
    commit_description,
    markdown_table,
    replace_section,
    write_atomically,
)
from quad_studies.study import Job

TUNED_DIR = package_data_dir("tuned")
SHIPPED, TUNED = "shipped", "tuned"


def gains_label(scheme: str, kind: str) -> str:
    if kind == TUNED:
        return "distribution-tuned"
    return "Table 1" if scheme == "proposed" else "paper-tuned"


def variants(args, scenario: str) -> dict:
    """variant name -> RunConfig, for every scheme: shipped, then tuned."""
    tuned_dir = Path(args.tuned) if args.tuned else TUNED_DIR
    overrides = [f"plant.duration_s={args.duration!r}"] if args.duration is not None else []
    out = {}
    for scheme in args.schemes:
        out[f"{scheme}/{SHIPPED}"] = load_run_config(scenario, overrides, scheme=scheme)
        path = tuned_dir / f"{scheme}.yaml"
        if not path.is_file():
            raise CompareError(f"no tuned gains for {scheme}: {path} does not exist (quad tune {scheme} writes it; "
                               "--tuned DIR)")
        out[f"{scheme}/{TUNED}"] = load_run_config(scenario, overrides, scheme=scheme,
                                                   layers=(parameter_file_layer(path),))
    return out


def _percentiles(values):
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return (float(np.percentile(values, 50)), float(np.percentile(values, 95))) if values.size else (math.nan,) * 2


def _median(values):
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else math.nan


def summarise(outcomes: list[dict]) -> dict:
    from quad_studies.tune import member_cost

    flown = [o for o in outcomes if o["status"] in FLOWN]
    completed = sum(o["status"] == COMPLETED for o in outcomes)
    failures: dict[str, int] = {}
    for o in outcomes:
        if o["status"] != COMPLETED:
            failures[o["status"]] = failures.get(o["status"], 0) + 1
    return {
        "members": len(outcomes), "completed": completed, "flown": len(flown),
        "success_rate": completed / len(outcomes), "reached_end_rate": len(flown) / len(outcomes),
        "tracking_rate": completed / len(flown) if flown else math.nan,
        "failures": dict(sorted(failures.items())),
        "rmse": {a: dict(zip(("p50", "p95"), _percentiles([o["rmse"][a] for o in flown]))) for a in ("x", "y", "z")},
        "effort_rms_median": {u: _median([o["effort_rms"][u] for o in flown]) for u in ("u2", "u3")},
        "chattering_median": {u: _median([o["chattering"][u] for o in flown]) for u in ("u2", "u3")},
        "saturation_time_s_mean": float(np.mean([o["saturation_time_s"] for o in flown])) if flown else math.nan,
        "mean_cost": float(np.mean([member_cost(o) for o in outcomes])),
    }


def table(summary: dict) -> str:
    def cm(v):
        return "-" if not math.isfinite(v) else f"{100 * v:.2f}"

    header = ["scheme", "gains", "success", "reached end", "tracked", "x p50 / p95 [cm]", "y p50 / p95 [cm]",
              "z p50 / p95 [cm]", "RMS u2, u3 [N]", "chattering u2, u3 [1/s]", "rotor at a limit [s]", "mean J"]
    rows = []
    for name, v in summary.items():
        scheme, kind = name.split("/")
        rows.append([scheme, gains_label(scheme, kind), f"{100 * v['success_rate']:.0f} %",
                     f"{100 * v['reached_end_rate']:.0f} %",
                     "-" if not math.isfinite(v["tracking_rate"]) else f"{100 * v['tracking_rate']:.0f} %",
                     *[f"{cm(v['rmse'][a]['p50'])} / {cm(v['rmse'][a]['p95'])}" for a in ("x", "y", "z")],
                     ", ".join(f"{v['effort_rms_median'][u]:.3g}" for u in ("u2", "u3")),
                     ", ".join(f"{v['chattering_median'][u]:.3g}" for u in ("u2", "u3")),
                     f"{v['saturation_time_s_mean']:.3g}", f"{v['mean_cost']:.4g}"])
    return markdown_table(header, rows)


def cmd_held_out(args) -> int:
    from quad_bringup.distribution import load_distribution
    from quad_studies.member_eval import fly_and_measure
    from quad_studies.member_study import _finite_or_none

    try:
        if args.members is None or args.members < 1:
            raise CompareError("--distribution needs --members N with N >= 1")
        if len(set(args.schemes)) != len(args.schemes):
            raise CompareError(f"--schemes names a scheme twice: {' '.join(args.schemes)}")
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise CompareError(f"--duration must be a positive number of seconds, got {args.duration!r}")
        out = Path(args.out) if args.out else Path("runs") / (time.strftime("%Y%m%d-%H%M%S") + "-held-out")
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise CompareError(f"output directory {out} exists and is not an empty directory; choose another --out")
        results_path = Path(args.docs_dir) / RESULTS_FILE
        if args.update_docs:
            if not results_path.is_file():
                raise CompareError(f"--update-docs: {results_path} does not exist")
            replace_section(results_path.read_text(), "", HELD_OUT_MARKERS)
        dist = load_distribution(args.distribution)
        context = variants(args, dist.scenario)
        members = list(range(args.members))
        layers = {m: dist.member_layer(m) for m in members}
        first = next(iter(context.values()))
        from quad_bringup.graph_config import with_layer

        for m in members:  # a member the vehicle cannot fly stops the comparison before it begins
            with_layer(first, layers[m])
    except (CompareError, ParameterError) as err:
        print(f"quad: error: {err}", file=sys.stderr)
        return 2
    # Members of one trajectory next to each other: a chunk then batches them together.
    order = sorted(members, key=lambda m: (dist.trajectory_of(m).name, m))
    items = [(Job(m, v), layers[m]) for v in context for m in order]
    from quad_studies.member_study import map_for_command

    scheduler = None if args.in_process or args.scheduler is None else args.scheduler
    results, engine_name, wall, code = map_for_command(
        "quad compare", scheduler, args.workers, fly_and_measure, context, items, 64, quiet=args.quiet,
        what=f"{len(items)} member flights ({len(context)} variants)")
    if results is None:
        return code
    summary = {v: summarise([results[Job(m, v)] for m in members]) for v in context}
    command = (f"scripts/quad compare --distribution {args.distribution} --members {args.members}"
               + (f" --schemes {' '.join(args.schemes)}" if list(args.schemes) != list(SCHEMES) else "")
               + (f" --duration {args.duration:g}" if args.duration is not None else "")
               + (f" --tuned {args.tuned}" if args.tuned else "") + " --update-docs")
    trajectories = {}
    for m in members:
        trajectories[dist.trajectory_of(m).name] = trajectories.get(dist.trajectory_of(m).name, 0) + 1
    section = "\n".join([
        "### Generated held-out comparison", "",
        f"Generated by `{command}` on {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC at commit "
        f"`{commit_description()}`: members 0..{args.members - 1} of `{Path(args.distribution).name}` "
        f"(seed {dist.seed}; "
        + ", ".join(f"{n} {k}" for k, n in sorted(trajectories.items())) + "), every variant on the same members; "
        f"{len(items)} flights in {wall:.0f} s on {engine_name}. RMSE after the settling window over the members "
        "that reached the end; success = reached the end and tracked (graph.tracking.*); J = the tuner's "
        "objective (docs/tuning.md), failures included.", "",
        table(summary), ""])
    out.mkdir(parents=True, exist_ok=True)
    write_atomically(out / "held_out.md", section + "\n")
    write_atomically(out / "held_out.json", json.dumps(_finite_or_none(
        {"distribution": args.distribution, "seed": dist.seed, "members": members, "engine": engine_name,
         "wall_time_s": wall, "summary": summary,
         "results": {f"{j.variant}/{j.member}": results[j] for j in sorted(results)}}), indent=2) + "\n")
    print(section)
    if args.update_docs:
        write_atomically(results_path, replace_section(results_path.read_text(), section, HELD_OUT_MARKERS))
        print(f"quad compare: wrote {results_path}", file=sys.stderr)
    print(f"quad compare: wrote {out}", file=sys.stderr)
    return 0
