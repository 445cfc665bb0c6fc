#!/usr/bin/env python3
"""Robustness study: every scheme under disturbance, parameter mismatch, sensor noise and initial offsets.

Every run is the paper scenario (15 s) on the in-process batch simulator (quad_bringup.batch.simulate_batch,
NumPy array backend), one batch per scheme (quad_bringup.graph_config.SCHEMES) with the same members, so the
schemes meet identical draws (quad_bringup.robustness):

(i)  Monte Carlo: disturbance amplitude x [0.5, 1.5] and frequency [0.4, 1.6] rad/s per axis, random phase;
     mass and inertia each x [0.7, 1.3] (controllers keep the nominal model); initial offsets up to 10 cm
     and 0.05 rad per axis; Gaussian sensor noise on every measured state. Success rate (no limit broken)
     with failure reasons; median / p90 / p95 / max of the per-member RMSE per axis; box plots.
(ii) One-factor sweeps, everything else as in the paper scenario: mass and inertia x 0.5 .. 1.5,
     disturbance amplitude x 0 .. 8, disturbance frequency 0.2 .. 8 rad/s, sensor noise x 0 .. 16.

Prints markdown tables and writes them to docs/robustness.md (``--output``) and the two figures to
docs/figures/ (``--figures``). Everything above the conclusions marker is rewritten by each run; the
hand-written conclusions below it are kept (review them when the figures change).

    .venv/bin/python scripts/study_robustness.py                 # regenerate docs/robustness.md (4-5 min)
    .venv/bin/python scripts/study_robustness.py --members 40 --no-write   # a quick look
"""

from __future__ import annotations

import argparse
import datetime
import io
import math
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

try:
    import quad_bringup  # noqa: F401
except ImportError:  # not run from the project venv: use the source tree
    sys.path[:0] = [str(p) for p in sorted((REPO / "src").glob("*/")) if (p / "setup.py").is_file()]

import numpy as np  # noqa: E402
from generated_doc import write_keeping_conclusions  # noqa: E402  (beside this script)
from study_step_size import machine  # noqa: E402  (beside this script)

from quad_bringup.batch import AXES, simulate_batch  # noqa: E402
from quad_bringup.compare import markdown_table  # noqa: E402
from quad_bringup.graph_config import SCHEMES, load_run_config  # noqa: E402
from quad_bringup.robustness import (  # noqa: E402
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


def configs(duration):
    extra = [f"plant.duration_s={duration}"] if duration else []
    return {s: load_run_config("paper", extra, scheme=s) for s in SCHEMES}


def monte_carlo(cfgs, members: int, seed: int, progress) -> dict:
    results = {}
    for scheme, cfg in cfgs.items():
        results[scheme] = simulate_batch(cfg, MONTE_CARLO, size=members, seed=seed)
        progress(f"Monte Carlo {scheme}", results[scheme])
    return results


def monte_carlo_section(results: dict, members: int, seed: int) -> str:
    stats = {s: error_statistics(r) for s, r in results.items()}
    summary = markdown_table(
        ["scheme", "completed", "success rate", "failures (reason: count, median failure time)"],
        [[s, f"{st['completed']}/{st['size']}", f"{100.0 * st['success_rate']:.1f} %",
          ", ".join(f"{k}: {n}, {np.nanmedian(results[s].failure_time_s[results[s].status == k]):.2f} s"
                    for k, n in st["failures"].items()) or "none"] for s, st in stats.items()])
    rows = [[axis, s] + [g(getattr(stats[s]["rmse"][axis], f)) for f in ("median", "p90", "p95", "max")]
            for axis in AXES for s in stats]
    spec = MONTE_CARLO
    return "\n".join([
        f"### (i) Monte Carlo, {members} members per scheme, seed {seed}",
        "",
        f"Every scheme flies the same {members} members: disturbance amplitude x "
        f"{spec.disturbance_amplitude_scale} per axis (of 2), frequency {spec.disturbance_frequency_rad_s} rad/s "
        f"per axis, random phase; mass x {spec.mass_scale} and inertia x {spec.inertia_scale} (the controllers "
        f"keep the nominal model); initial offsets in {spec.initial_position_offset_m} m and "
        f"{spec.initial_attitude_offset_rad} rad per axis; sensor noise std {spec.noise_position_m} m, "
        f"{spec.noise_velocity_m_s} m/s, {spec.noise_angle_rad} rad, {spec.noise_rate_rad_s} rad/s. A member "
        "fails when it breaks a plant limit (tilt 1.4 rad, 50 m, 50 rad/s, 50 m/s).",
        "",
        summary,
        "",
        "Per-member RMSE over t >= 2 s of the completed members [m, rad]:",
        "",
        markdown_table(["axis", "scheme", "median", "p90", "p95", "max"], rows),
        "",
        "![Monte Carlo RMSE per axis and scheme](figures/robustness_monte_carlo.png)",
    ])


def worst(result, axes, m) -> float:
    return max(float(result.rmse[a][m]) for a in axes)


def sweeps(cfgs, seed: int, progress) -> dict:
    """factor -> scheme -> list over levels of (statuses, worst position RMSEs, worst attitude RMSEs)."""
    out = {}
    for factor, (_, levels) in SWEEPS.items():
        out[factor] = {}
        for scheme, cfg in cfgs.items():
            if factor == "noise":
                rows = []
                for level in levels:
                    r = simulate_batch(cfg, noise_spec(level), size=NOISE_MEMBERS, seed=seed)
                    rows.append(([str(s) for s in r.status], [worst(r, POSITION_AXES, m) for m in range(r.size)],
                                 [worst(r, ATTITUDE_AXES, m) for m in range(r.size)], r))
                progress(f"sweep {factor} {scheme}", rows[-1][3])
            else:
                r = simulate_batch(cfg, size=len(levels), seed=seed, draws=sweep_draws(cfg, factor, levels))
                rows = [([str(r.status[m])], [worst(r, POSITION_AXES, m)], [worst(r, ATTITUDE_AXES, m)], r)
                        for m in range(r.size)]
                progress(f"sweep {factor} {scheme}", r)
            out[factor][scheme] = rows
    return out


def sweep_cell(statuses, position, attitude) -> str:
    ok = [i for i, s in enumerate(statuses) if s == "completed"]
    if len(statuses) == 1:
        return f"{g(position[0])} / {g(attitude[0])}" if ok else f"**{statuses[0]}**"
    failed = len(statuses) - len(ok)
    body = (f"{g(float(np.median([position[i] for i in ok])))} / {g(float(np.median([attitude[i] for i in ok])))}"
            if ok else "-")
    return body + (f" (**{failed} failed**)" if failed else "")


def sweeps_section(data: dict) -> str:
    parts = ["### (ii) One-factor sweeps",
             "",
             "One quantity changed, everything else as in the paper scenario (nominal model, D_i = 2 sin(0.8 t), "
             "no noise, initial state 0.001). Each cell: worst position RMSE (max over x, y, z) [m] / worst "
             "attitude RMSE (max over phi, theta, psi) [rad] over t >= 2 s, or the limit a run broke (bold). The "
             f"noise rows give the median over {NOISE_MEMBERS} members and how many failed. Mass and "
             "inertia are the true plant's over the nominal the controllers assume.",
             "",
             "![One-factor sweeps](figures/robustness_sweeps.png)"]
    for factor, (label, levels) in SWEEPS.items():
        rows = [[f"{level:g}"] + [sweep_cell(*data[factor][s][i][:3]) for s in SCHEMES]
                for i, level in enumerate(levels)]
        parts += ["", f"**{label}**", "", markdown_table([label] + list(SCHEMES), rows)]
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

    fig = Figure(figsize=(10.0, 6.4), dpi=dpi, layout="constrained")
    axes = fig.subplots(2, 3)
    schemes = list(results)
    for ax, axis in zip(axes.flat, AXES):
        data = [results[s].rmse[axis][results[s].completed] for s in schemes]
        ax.boxplot(data, tick_labels=schemes, whis=(5, 95), showfliers=True, flierprops={"markersize": 2})
        ax.set_yscale("log")
        ax.set_title(f"RMSE {axis} [{'m' if axis in POSITION_AXES else 'rad'}]")
        ax.tick_params(axis="x", labelrotation=20, labelsize="small")
        ax.grid(True, alpha=0.3, which="both")
    rates = ", ".join(f"{s} {100.0 * results[s].success_rate:.1f} %" for s in schemes)
    fig.suptitle(f"Monte Carlo, {results[schemes[0]].size} members per scheme (whiskers 5-95 %); "
                 f"completed: {rates}", fontsize="medium")
    save_png(fig, path)


def plot_sweeps(data: dict, path: Path, dpi: int) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 2.1 * len(SWEEPS) + 0.6), dpi=dpi, layout="constrained")
    axes = fig.subplots(len(SWEEPS), 2, squeeze=False)
    for row, (factor, (label, levels)) in enumerate(SWEEPS.items()):
        for col, (name, which) in enumerate((("worst position RMSE [m]", 1), ("worst attitude RMSE [rad]", 2))):
            ax = axes[row, col]
            for i, scheme in enumerate(SCHEMES):
                cells = data[factor][scheme]
                ys, fails = [], []
                for level, cell in zip(levels, cells):
                    ok = [v for s, v in zip(cell[0], cell[which]) if s == "completed"]
                    ys.append(float(np.median(ok)) if ok else math.nan)
                    if len(ok) < len(cell[0]):
                        fails.append(level)
                ax.plot(levels, ys, "o-", color=f"C{i}", ms=3, lw=1.2, label=scheme)
                if fails:
                    ax.plot(fails, [1.0] * len(fails), "x", color=f"C{i}", ms=7, mew=2,
                            transform=ax.get_xaxis_transform())
            ax.set_yscale("log")
            ax.set_xlabel(label, fontsize="small")
            ax.set_ylabel(name, fontsize="small")
            ax.grid(True, alpha=0.3, which="both")
            if row == 0 and col == 0:
                ax.legend(fontsize="small", ncol=2)
    fig.suptitle("One-factor sweeps (x at the top: a run broke a limit; noise: median of "
                 f"{NOISE_MEMBERS} members)", fontsize="medium")
    save_png(fig, path)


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
    parser.add_argument("--dpi", type=int, default=100, help="resolution of the figures")
    parser.add_argument("--no-write", action="store_true", help="print only (no markdown, no figures)")
    args = parser.parse_args(argv)
    if args.members < 1 or args.seed < 0:
        parser.error("--members must be >= 1 and --seed >= 0")

    def progress(label, r):
        print(f"  {label}: {r.n_completed}/{r.size} completed, {r.wall_time_s:.1f} s", file=sys.stderr, flush=True)

    started = datetime.datetime.now(datetime.UTC)
    host = machine()
    start = time.perf_counter()
    cfgs = configs(args.duration)
    mc = monte_carlo(cfgs, args.members, args.seed, progress)
    mc_time = time.perf_counter() - start
    sweep_data = sweeps(cfgs, args.seed, progress)
    total = time.perf_counter() - start
    duration = args.duration if args.duration else cfgs["proposed"].node("plant")["duration_s"]
    command = COMMAND + (f" --members {args.members}" if args.members != DEFAULT_MEMBERS else "") + \
        (f" --seed {args.seed}" if args.seed else "")
    head = "\n".join([
        "# Robustness study",
        "",
        f"Generated file: `{command}` regenerates everything above the conclusions marker "
        "(the conclusions are hand-written and kept), and the two figures in [figures/](figures/).",
        f"Generated {started:%Y-%m-%d %H:%M} UTC on {host}; {total:.0f} s in all ({mc_time:.0f} s of them "
        f"the Monte Carlo batches, {len(SCHEMES) * args.members / mc_time:.0f} runs/s).",
        "",
        f"Scenario: paper ({duration:g} s; steps on x_d and y_d, z_d = sin t, psi_d = sin 0.8t) on the batch "
        "simulator `quad_bringup.batch.simulate_batch` (NumPy array backend; the same law objects as the "
        "oracle and the graph), each scheme as its `--scheme` preset with the gains of [tuning.md](tuning.md). "
        "Errors as `quad_bringup.metrics.compute_metrics` defines them (settling window 2 s; x, y, z against "
        "the prefiltered reference, phi, theta against the filtered desired angles), on the true state. "
        f"Seed {args.seed}: member m of every batch draws from `SeedSequence({args.seed}, spawn_key=(m, 0))` "
        "(values) and `(m, 1)` (noise), so every scheme meets the same members and one member can be re-run "
        "alone (`simulate_batch(..., size=1, first_member=m)`).",
    ])
    body = "\n\n".join([head, monte_carlo_section(mc, args.members, args.seed), sweeps_section(sweep_data)]) + "\n"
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
