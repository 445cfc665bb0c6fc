#!/usr/bin/env python3
"""Robustness study: every scheme under disturbance, parameter mismatch, sensor noise and initial offsets.

Every run is the paper scenario (15 s) on the in-process batch simulator (quad_studies.batch.simulate_batch,
NumPy array backend), one batch per scheme (quad_bringup.graph_config.SCHEMES) and control allocation
(``attitude_controller.allocation``: prioritized, the default, and none, the paper's plant clipping) with the
same members, so every combination meets identical draws (quad_studies.robustness):

(i)  Monte Carlo: disturbance amplitude x [0.5, 1.5] and frequency [0.4, 1.6] rad/s per axis, random phase;
     mass and inertia each x [0.7, 1.3] (controllers keep the nominal model); initial offsets up to 10 cm
     and 0.05 rad per axis; Gaussian noise on the odometry. Success = the member completed and tracked
     (no plant limit broken, no error beyond graph.tracking.* after the settling window), with the reasons
     of the others; median / p95 of the per-member RMSE per axis; box plots.
(ii) One-factor sweeps, everything else as in the paper scenario: mass and inertia x 0.5 .. 1.5,
     disturbance amplitude x 0 .. 8, disturbance frequency 0.2 .. 8 rad/s, sensor noise x 0 .. 16.

Prints markdown tables and writes them to docs/robustness.md (``--output``) and the two figures to
docs/figures/ (``--figures``). Everything above the conclusions marker is rewritten by each run; the
hand-written conclusions below it are kept (review them when the figures change).

    .venv/bin/python scripts/study_robustness.py                 # regenerate docs/robustness.md (--jobs: cores)
    .venv/bin/python scripts/study_robustness.py --members 40 --no-write   # a quick look
"""

from __future__ import annotations

import argparse
import concurrent.futures
import datetime
import io
import math
import multiprocessing
import os
import sys
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

try:
    import quad_bringup  # noqa: F401
except ImportError:  # not run from the project venv: use the source tree
    sys.path[:0] = [str(p) for p in sorted((REPO / "src").glob("*/")) if (p / "setup.py").is_file()]

import numpy as np  # noqa: E402
from generated_doc import write_keeping_conclusions  # noqa: E402  (beside this script)
from study_step_size import machine  # noqa: E402  (beside this script)

from quad_attitude_ctrl.allocation import ALLOCATIONS  # noqa: E402
from quad_bringup.graph_config import SCHEMES, load_run_config  # noqa: E402
from quad_common.metrics import COMPLETED, TRACKING_LOST, TrackingBounds  # noqa: E402
from quad_studies.batch import AXES, simulate_batch  # noqa: E402
from quad_studies.results_doc import markdown_table  # noqa: E402
from quad_studies.robustness import (  # noqa: E402
    MONTE_CARLO,
    SWEEPS,
    error_statistics,
    noise_spec,
    sweep_draws,
)

COMMAND = ".venv/bin/python scripts/study_robustness.py"
DEFAULT_MEMBERS = 500
NOISE_MEMBERS = 20  # members per level of the noise sweep (noise is drawn per member)
POSITION_AXES, ATTITUDE_AXES = ("x", "y", "z"), ("phi", "theta", "psi")


def g(v: float, digits: int = 3) -> str:
    return f"{v:.{digits}g}" if np.isfinite(v) else "-"


ALLOCATION_ORDER = tuple(reversed(ALLOCATIONS))  # prioritized (the default) first, then none
SHORT = {"prioritized": "on", "none": "off"}


def configs(duration):
    """(scheme, allocation) -> run configuration."""
    extra = [f"plant.duration_s={duration}"] if duration else []
    return {(s, a): load_run_config("paper", [*extra, f"attitude_controller.allocation={a}"], scheme=s)
            for s in SCHEMES for a in ALLOCATION_ORDER}


def label(key) -> str:
    scheme, allocation = key
    return f"{scheme}, allocation {SHORT[allocation]}"


def monte_carlo_batch(cfg, members: int, seed: int):
    """One (scheme, allocation)'s Monte Carlo batch and the lines that report it."""
    r = simulate_batch(cfg, MONTE_CARLO, size=members, seed=seed)
    return r, [("Monte Carlo", r)]


def outcome_cell(result) -> str:
    """How the members that did not complete and track ended: the reason, the count and the median time."""
    parts = []
    for reason, n in sorted(result.failure_counts().items()):
        which = result.status == reason
        when = f"{np.nanmedian(result.failure_time_s[which]):.2f} s"
        if reason == TRACKING_LOST:
            axes = dict(sorted(Counter(str(a) for a in result.lost_axis[which]).items()))
            reason = "tracking_lost (" + ", ".join(f"{a} {k}" for a, k in axes.items()) + ")"
        parts.append(f"{reason}: {n}, {when}")
    return "; ".join(parts) or "none"


def monte_carlo_section(results: dict, members: int, seed: int, bounds: TrackingBounds) -> str:
    stats = {k: error_statistics(r) for k, r in results.items()}
    summary = markdown_table(
        ["scheme", "allocation", "completed and tracked", "reached the end", "the others (reason: count, median time)"],
        [[k[0], k[1], f"{st['completed']}/{st['size']} ({100.0 * st['success_rate']:.1f} %)",
          f"{st['flown']}/{st['size']}", outcome_cell(results[k])] for k, st in stats.items()])
    p95 = markdown_table(
        ["scheme", "allocation"] + [f"{axis} [{'m' if axis in POSITION_AXES else 'rad'}]" for axis in AXES],
        [[k[0], k[1]] + [f"{g(st['rmse'][axis].median)} / {g(st['rmse'][axis].p95)}" for axis in AXES]
         for k, st in stats.items()])
    spec = MONTE_CARLO
    return "\n".join([
        f"### (i) Monte Carlo, {members} members per scheme and allocation, seed {seed}",
        "",
        f"Every scheme flies the same {members} members, with the control allocation on (`prioritized`, the "
        f"default) and off (`none`: the plant clips each rotor): disturbance amplitude x "
        f"{spec.disturbance_amplitude_scale} per axis (of 2), frequency {spec.disturbance_frequency_rad_s} rad/s "
        f"per axis, random phase; mass x {spec.mass_scale} and inertia x {spec.inertia_scale} (the controllers "
        f"keep the nominal model); initial offsets in {spec.initial_position_offset_m} m and "
        f"{spec.initial_attitude_offset_rad} rad per axis; odometry noise std {spec.noise_position_m} m, "
        f"{spec.noise_velocity_m_s} m/s (body), {spec.noise_angle_rad} rad, {spec.noise_rate_rad_s} rad/s (body "
        "rates), the plant node's noise model (quad_plant.sensor_noise). A member *completes* when it breaks no "
        "plant limit (tilt 1.4 rad, 50 m, 50 rad/s, 50 m/s) and *tracks* when no error leaves its bound after "
        f"the settling window ({bounds.settle_s:g} s; graph.tracking.*: x, y, z "
        f"{', '.join(f'{b:g}' for b in bounds.max_error[:3])} m, phi, theta, psi "
        f"{', '.join(f'{b:g}' for b in bounds.max_error[3:])} rad); tracking_lost names the axis that left first.",
        "",
        summary,
        "",
        f"Per-member RMSE over t >= {bounds.settle_s:g} s of the members that reached the end, median / p95:",
        "",
        p95,
        "",
        "![Monte Carlo RMSE per axis, scheme and allocation](figures/robustness_monte_carlo.png)",
    ])


def worst(result, axes, m) -> float:
    return max(float(result.rmse[a][m]) for a in axes)


def key_sweeps(cfg, seed: int):
    """One (scheme, allocation)'s sweeps: factor -> list over levels of (statuses, worst position RMSEs, worst
    attitude RMSEs, lost axes, worst of the x and y RMSEs); and the lines that report them."""
    out, reports = {}, []
    for factor, (_, levels) in SWEEPS.items():
        if factor == "noise":
            rows = []
            for level in levels:
                r = simulate_batch(cfg, noise_spec(level), size=NOISE_MEMBERS, seed=seed)
                rows.append(([str(s) for s in r.status], [worst(r, POSITION_AXES, m) for m in range(r.size)],
                             [worst(r, ATTITUDE_AXES, m) for m in range(r.size)], list(r.lost_axis),
                             [worst(r, ("x", "y"), m) for m in range(r.size)]))
                reports.append((f"sweep {factor} x {level:g}", r))
        else:
            r = simulate_batch(cfg, size=len(levels), seed=seed, draws=sweep_draws(cfg, factor, levels))
            rows = [([str(r.status[m])], [worst(r, POSITION_AXES, m)], [worst(r, ATTITUDE_AXES, m)],
                     [str(r.lost_axis[m])], [worst(r, ("x", "y"), m)]) for m in range(r.size)]
            reports.append((f"sweep {factor}", r))
        out[factor] = rows
    return out, reports


def run_study(cfgs, members: int, seed: int, jobs: int, progress):
    """Every (scheme, allocation)'s Monte Carlo batch and sweeps, as tasks on ``jobs`` worker processes (forked:
    each batch is independent, so the results are those of one process). Returns ({key: BatchResult},
    {factor: {key: rows}}, the Monte Carlo batches' summed wall time) in the order of ``cfgs``."""
    tasks = [(key, "mc", monte_carlo_batch, (cfg, members, seed)) for key, cfg in cfgs.items()]
    tasks += [(key, "sweeps", key_sweeps, (cfg, seed)) for key, cfg in cfgs.items()]
    done = {}
    context = multiprocessing.get_context("fork")
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        futures = {pool.submit(function, *arguments): (key, kind) for key, kind, function, arguments in tasks}
        for future in concurrent.futures.as_completed(futures):
            key, kind = futures[future]
            done[key, kind], reports = future.result()
            for name, r in reports:
                progress(f"{name} {label(key)}", r)
    mc = {key: done[key, "mc"] for key in cfgs}
    sweep_data = {factor: {key: done[key, "sweeps"][factor] for key in cfgs} for factor in SWEEPS}
    return mc, sweep_data, sum(r.wall_time_s for r in mc.values())


def sweep_cell(statuses, position, attitude, lost) -> str:
    flown = [i for i, s in enumerate(statuses) if s in (COMPLETED, TRACKING_LOST)]
    if len(statuses) == 1:
        if not flown:
            return f"**{statuses[0]}**"
        return f"{g(position[0])} / {g(attitude[0])}" + (f" (lost {lost[0]})" if statuses[0] == TRACKING_LOST else "")
    failed = len(statuses) - len(flown)
    untracked = sum(1 for s in statuses if s == TRACKING_LOST)
    body = (f"{g(float(np.median([position[i] for i in flown])))} / "
            f"{g(float(np.median([attitude[i] for i in flown])))}" if flown else "-")
    notes = ([f"**{failed} failed**"] if failed else []) + ([f"{untracked} lost track"] if untracked else [])
    return body + (f" ({', '.join(notes)})" if notes else "")


def sweeps_section(data: dict) -> str:
    parts = ["### (ii) One-factor sweeps",
             "",
             "One quantity changed, everything else as in the paper scenario (nominal model, D_i = 2 sin(0.8 t), "
             "no noise, initial state 0.001). Each cell: worst position RMSE (max over x, y, z) [m] / worst "
             "attitude RMSE (max over phi, theta, psi) [rad] over the settling window, `(lost AXIS)` when the run "
             "reached the end but lost track, or the limit a run broke (bold). Columns: each scheme with the "
             "allocation on (`prioritized`) and off (`none`). The noise rows give the median over "
             f"{NOISE_MEMBERS} members and how many failed or lost track. Mass and inertia are the true plant's "
             "over the nominal the controllers assume.",
             "",
             "![One-factor sweeps](figures/robustness_sweeps.png)"]
    keys = list(next(iter(data.values())))
    header = [f"{s} {SHORT[a]}" for s, a in keys]
    for factor, (name, levels) in SWEEPS.items():
        rows = [[f"{level:g}"] + [sweep_cell(*data[factor][k][i][:4]) for k in keys] for i, level in enumerate(levels)]
        parts += ["", f"**{name}** (allocation on / off per scheme)", "", markdown_table([name] + header, rows)]
    return "\n".join(parts)


def save_png(fig, path: Path) -> None:
    """A 64-colour PNG: the figures have a handful of colours, and a full RGBA PNG of the sweeps is about
    four times larger (270 KB against 70 KB at 100 dpi)."""
    from PIL import Image

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    buffer.seek(0)
    with Image.open(buffer) as image:
        image.convert("RGB").quantize(colors=64).save(path, optimize=True)


def plot_monte_carlo(results: dict, path: Path, dpi: int) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 7.0), dpi=dpi, layout="constrained")
    axes = fig.subplots(2, 3)
    keys = list(results)
    names = [f"{s}\n{SHORT[a]}" for s, a in keys]
    for ax, axis in zip(axes.flat, AXES):
        data = [results[k].rmse[axis][results[k].flown] for k in keys]
        boxes = ax.boxplot(data, tick_labels=names, whis=(5, 95), showfliers=True, flierprops={"markersize": 2},
                           patch_artist=True)
        for patch, (_, allocation) in zip(boxes["boxes"], keys):
            patch.set_facecolor("C0" if allocation == "prioritized" else "C7")
            patch.set_alpha(0.5)
        ax.set_yscale("log")
        ax.set_title(f"RMSE {axis} [{'m' if axis in POSITION_AXES else 'rad'}]")
        ax.tick_params(axis="x", labelsize="x-small")
        ax.grid(True, alpha=0.3, which="both")
    rates = ", ".join(f"{s} {SHORT[a]} {100.0 * results[s, a].success_rate:.0f} %" for s, a in keys)
    fig.suptitle(f"Monte Carlo, {results[keys[0]].size} members per scheme, allocation on (blue) / off (grey), "
                 f"whiskers 5-95 %; completed and tracked: {rates}", fontsize="small")
    save_png(fig, path)


def plot_sweeps(data: dict, path: Path, dpi: int) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 2.1 * len(SWEEPS) + 0.6), dpi=dpi, layout="constrained")
    axes = fig.subplots(len(SWEEPS), 2, squeeze=False)
    for row, (factor, (factor_label, levels)) in enumerate(SWEEPS.items()):
        for col, (name, which) in enumerate((("worst position RMSE [m]", 1), ("worst attitude RMSE [rad]", 2))):
            ax = axes[row, col]
            for key, cells in data[factor].items():
                i = SCHEMES_ORDER.index(key[0])  # one colour per scheme
                ys, fails = [], []
                for level, cell in zip(levels, cells):
                    ok = [v for s, v in zip(cell[0], cell[which]) if s in (COMPLETED, TRACKING_LOST)]
                    ys.append(float(np.median(ok)) if ok else math.nan)
                    if len(ok) < len(cell[0]):
                        fails.append(level)
                style = "-" if key[1] == "prioritized" else ":"
                ax.plot(levels, ys, "o" + style, color=f"C{i}", ms=3, lw=1.2, label=label(key))
                if fails:
                    ax.plot(fails, [1.0] * len(fails), "x", color=f"C{i}", ms=7, mew=2,
                            transform=ax.get_xaxis_transform())
            ax.set_yscale("log")
            ax.set_xlabel(factor_label, fontsize="small")
            ax.set_ylabel(name, fontsize="small")
            ax.grid(True, alpha=0.3, which="both")
            if row == 0 and col == 0:
                ax.legend(fontsize="x-small", ncol=2)
    fig.suptitle("One-factor sweeps, allocation on (solid) / off (dotted) (x at the top: a run broke a limit; noise: "
                 f"median of {NOISE_MEMBERS} members)", fontsize="medium")
    save_png(fig, path)


SCHEMES_ORDER = tuple(SCHEMES)
TARGET_LEVELS = {"mass": (0.7, 1.3), "inertia": (0.7, 1.3)}


def targets_section(mc: dict, data: dict) -> str:
    """The issue's targets, as measured here (issue 10): the proposed scheme with the allocation on."""
    lines = ["### (iii) Targets (proposed scheme, allocation on)", "",
             "| target | measured | met |", "|---|---|---|"]
    for factor, levels in TARGET_LEVELS.items():
        all_levels = SWEEPS[factor][1]
        for level in levels:
            statuses, _, _, lost, xy = data[factor]["proposed", "prioritized"][all_levels.index(level)]
            lines.append(f"| {factor} x {level:g}: x, y RMSE <= 3 cm, no tracking_lost | max(x, y) RMSE "
                         f"{g(xy[0])} m, {statuses[0]}" + (f" ({lost[0]})" if lost[0] else "")
                         + f" | {'yes' if statuses[0] == COMPLETED and xy[0] <= 0.03 else 'no'} |")
    r = mc["proposed", "prioritized"]
    lines.append(f"| Monte Carlo: 100 % complete and track | {100.0 * r.success_rate:.1f} % "
                 f"({r.n_completed}/{r.size}) | {'yes' if r.success_rate == 1.0 else 'no'} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", type=Path, default=REPO / "docs" / "robustness.md",
                        help="markdown file to write (default docs/robustness.md)")
    parser.add_argument("--figures", type=Path, default=REPO / "docs" / "figures",
                        help="where the two PNG figures go (default docs/figures)")
    parser.add_argument("--members", type=int, default=DEFAULT_MEMBERS,
                        help=f"Monte Carlo members per scheme (default {DEFAULT_MEMBERS})")
    parser.add_argument("--seed", type=int, default=0, help="seed of every batch (default 0)")
    parser.add_argument("--duration", type=float, default=None,
                        help="override the 15 s scenario duration (smoke runs; do not commit such output)")
    parser.add_argument("--jobs", type=int, default=len(os.sched_getaffinity(0)),
                        help="worker processes, one batch each at a time (default: the cores this process may use)")
    parser.add_argument("--dpi", type=int, default=100, help="resolution of the figures")
    parser.add_argument("--no-write", action="store_true", help="print only (no markdown, no figures)")
    args = parser.parse_args(argv)
    if args.members < 1 or args.seed < 0 or args.jobs < 1:
        parser.error("--members and --jobs must be >= 1 and --seed >= 0")

    def progress(name, r):
        print(f"  {name}: {r.n_completed}/{r.size} completed and tracked, {r.n_flown} reached the end, "
              f"{r.wall_time_s:.1f} s", file=sys.stderr, flush=True)

    started = datetime.datetime.now(datetime.UTC)
    host = machine()
    start = time.perf_counter()
    cfgs = configs(args.duration)
    mc, sweep_data, mc_time = run_study(cfgs, args.members, args.seed, args.jobs, progress)
    total = time.perf_counter() - start
    proposed = cfgs["proposed", "prioritized"].node("plant")
    duration = args.duration if args.duration else proposed["duration_s"]
    bounds = TrackingBounds.from_params(proposed)
    command = COMMAND + (f" --members {args.members}" if args.members != DEFAULT_MEMBERS else "") + \
        (f" --seed {args.seed}" if args.seed else "")
    head = "\n".join([
        "# Robustness study",
        "",
        f"Generated file: `{command}` regenerates everything above the conclusions marker "
        "(the conclusions are hand-written and kept), and the two figures in [figures/](figures/).",
        f"Generated {started:%Y-%m-%d %H:%M} UTC on {host}; {total:.0f} s in all on {args.jobs} worker "
        f"process(es); the Monte Carlo batches took {mc_time:.0f} s of process time "
        f"({len(cfgs) * args.members / mc_time:.0f} runs/s in one process).",
        "",
        f"Scenario: paper ({duration:g} s; steps on x_d and y_d, z_d = sin t, psi_d = sin 0.8t) on the batch "
        "simulator `quad_studies.batch.simulate_batch` (NumPy array backend; the same law objects as the "
        "oracle and the graph), each scheme as its `--scheme` preset with the gains of [tuning.md](tuning.md). "
        f"Errors as `quad_common.metrics.compute_metrics` defines them (settling window {bounds.settle_s:g} s; "
        "x, y, z against the prefiltered reference, phi, theta against the filtered desired angles), on the true "
        "state; the tracking verdict as `quad_common.metrics.tracking_exceeded` judges every run. "
        f"Seed {args.seed}: member m of every batch draws its values from `SeedSequence({args.seed}, "
        "spawn_key=(m, 0))` and its noise from the counter-based generator keyed by (seed, m, tick, channel), so "
        "every scheme meets the same members and one member can be re-run alone (`simulate_batch(..., size=1, "
        "first_member=m)`).",
    ])
    body = "\n\n".join([head, monte_carlo_section(mc, args.members, args.seed, bounds), sweeps_section(sweep_data),
                         targets_section(mc, sweep_data)]) + "\n"
    print(body)
    if not args.no_write:
        args.figures.mkdir(parents=True, exist_ok=True)
        plot_monte_carlo(mc, args.figures / "robustness_monte_carlo.png", args.dpi)
        plot_sweeps(sweep_data, args.figures / "robustness_sweeps.png", args.dpi)
        write_keeping_conclusions(args.output, body)
        print(f"wrote {args.figures / 'robustness_monte_carlo.png'} and robustness_sweeps.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
