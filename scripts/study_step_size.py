#!/usr/bin/env python3
"""Step-size convergence study: justifies the default loop rates and physics substeps.

Every run is the paper scenario (15 s) on the in-process oracle (quad_bringup.simulator.simulate, scalar
path, message conversions on), with the metrics of quad_common.metrics (errors over t >= 2 s):

(i)   physics substeps {1, 2, 4, 10} (RK4 steps per plant tick) at the default rates, each against a
      reference run with 20 substeps: max |difference| of the RMSE per axis and of the final state;
(ii)  inner/outer rates {(250, 50), (500, 100), (1000, 100), (1000, 200), (2000, 200)} Hz with the observer
      on: RMSE per axis and the observer's RMSE (d_hat - D on phi, theta, psi);
(iii) observer off vs on at the default rates.

Prints markdown tables and writes them to docs/study-step-size.md (``--output``). The file is generated:
everything above the conclusions marker is rewritten by each run; the hand-written conclusions below the
marker are kept (review them when the figures change).

    .venv/bin/python scripts/study_step_size.py          # regenerate docs/study-step-size.md
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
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

from quad_bringup.graph_config import load_run_config  # noqa: E402
from quad_bringup.simulator import simulate  # noqa: E402
from quad_common.metrics import STATE_SIGNALS, compute_metrics  # noqa: E402
from quad_common.params import ParameterError  # noqa: E402

AXES = ("x", "y", "z", "phi", "theta", "psi")
OBSERVER_AXES = ("phi", "theta", "psi")
SUBSTEPS = (1, 2, 4, 10)
REFERENCE_SUBSTEPS = 20
RATES = ((250, 50), (500, 100), (1000, 100), (1000, 200), (2000, 200))
COMMAND = ".venv/bin/python scripts/study_step_size.py"


def run(overrides: list[str], duration: float | None) -> dict:
    config = load_run_config("paper", list(overrides) + ([f"plant.duration_s={duration}"] if duration else []))
    start = time.perf_counter()
    result = simulate(config)
    wall = time.perf_counter() - start
    metrics = compute_metrics(result.log)
    final = np.array([result.log[name][-1] for name in STATE_SIGNALS]) if result.ticks else None
    return {"overrides": overrides, "status": result.status, "metrics": metrics, "final": final, "wall": wall,
            "rtf": result.end_time / wall, "ticks": result.ticks, "t_final": float(result.log["t"][-1])}


def rmse(r: dict, axis: str) -> float:
    return r["metrics"]["tracking"][axis]["rmse"]


def obs_rmse(r: dict, axis: str) -> float:
    return r["metrics"]["observer"][axis]["rmse"]


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" if i else "---" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def g(v: float, digits: int = 3) -> str:
    return f"{v:.{digits}g}" if np.isfinite(v) else str(v)


def study_substeps(duration, progress) -> str:
    reference = run([f"plant.physics_substeps={REFERENCE_SUBSTEPS}"], duration)
    progress(f"substeps {REFERENCE_SUBSTEPS} (reference)", reference)
    rows = []
    for n in SUBSTEPS:
        r = run([f"plant.physics_substeps={n}"], duration)
        progress(f"substeps {n}", r)
        d_rmse = [abs(rmse(r, a) - rmse(reference, a)) for a in AXES]
        rel = max(abs(rmse(r, a) / rmse(reference, a) - 1.0) for a in AXES)
        d_final = np.abs(r["final"] - reference["final"])
        rows.append([str(n), g(2.0 / n), r["status"]] + [g(v, 2) for v in d_rmse]
                    + [g(rel, 2), g(float(np.max(d_final[:6])), 2), g(float(np.max(d_final[6:])), 2),
                       f"{r['wall']:.2f}"])
    ref_rmse = ", ".join(f"{a} {g(rmse(reference, a))}" for a in AXES)
    header = (["substeps", "RK4 step [ms]", "status"] + [f"\\|dRMSE {a}\\|" for a in AXES]
              + ["max rel. dRMSE", "max \\|d final\\| pos/vel", "max \\|d final\\| angle/rate", "wall [s]"])
    return "\n".join([
        f"### (i) Physics substeps at 500 Hz / 100 Hz (reference: {REFERENCE_SUBSTEPS} substeps, "
        f"RK4 step 0.1 ms)",
        "",
        f"Reference RMSE [m, rad]: {ref_rmse}. Differences are absolute [m, rad]; \"final\" is the state at "
        f"the last logged tick (t = {reference['t_final']:g} s), split into position/velocity [m, m/s] and "
        "angle/rate [rad, rad/s] components. Wall time is one run on a shared machine (indicative only).",
        "",
        table(header, rows),
    ])


def rate_overrides(inner: float, outer: float) -> list[str]:
    """Overrides setting both rates. load_run_config validates after each override (outer must divide
    inner), so the order matters: lower the outer rate first when the inner rate goes down."""
    pair = [f"/**.timing.outer_rate_hz={outer}", f"/**.timing.inner_rate_hz={inner}"]
    try:
        load_run_config("paper", pair)
    except ParameterError:
        pair.reverse()
    return pair


def study_rates(duration, progress) -> str:
    rows = []
    for inner, outer in RATES:
        r = run(rate_overrides(inner, outer), duration)
        progress(f"rates {inner}/{outer}", r)
        rows.append([f"{inner} / {outer}", r["status"]] + [g(rmse(r, a)) for a in AXES]
                    + [g(obs_rmse(r, a)) for a in OBSERVER_AXES] + [f"{r['wall']:.2f}", f"{r['rtf']:.0f}x"])
    header = (["inner / outer [Hz]", "status"] + [f"RMSE {a}" for a in AXES]
              + [f"FDO RMSE {a}" for a in OBSERVER_AXES] + ["wall [s]", "real time"])
    return "\n".join([
        "### (ii) Loop rates, observer on (1 RK4 substep per tick)",
        "",
        "RMSE over t >= 2 s [m, rad]; FDO RMSE is d_hat - D [rad/s^2]. The plant, the observer and the "
        "attitude law run at the inner rate; reference, altitude and position at the outer rate.",
        "",
        table(header, rows),
    ])


def study_observer(duration, progress) -> str:
    rows = []
    for on in (False, True):
        r = run([f"attitude_controller.use_observer={'true' if on else 'false'}"], duration)
        progress(f"observer {'on' if on else 'off'}", r)
        rows.append(["on" if on else "off", r["status"]] + [g(rmse(r, a)) for a in AXES]
                    + [g(r["metrics"]["tracking"][a]["max_abs"]) for a in AXES])
    header = (["observer", "status"] + [f"RMSE {a}" for a in AXES] + [f"max\\|e\\| {a}" for a in AXES])
    return "\n".join([
        "### (iii) Observer compensation off vs on, 500 Hz / 100 Hz",
        "",
        "Off: the observer still runs but the attitude law does not use its estimate "
        "(`attitude_controller.use_observer=false`). Errors over t >= 2 s [m, rad].",
        "",
        table(header, rows),
    ])


def machine() -> str:
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:
        cpus = os.cpu_count()
    return (f"{platform.machine()}, nproc {cpus}, Python {platform.python_version()}, NumPy {np.__version__}, "
            f"load average {os.getloadavg()[0]:.1f} at start")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output", type=Path, default=REPO / "docs" / "study-step-size.md",
                        help="markdown file to write (default docs/study-step-size.md)")
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument("--duration", type=float, default=None,
                        help="override the 15 s scenario duration (smoke runs; do not commit such output)")
    args = parser.parse_args(argv)

    def progress(label, r):
        print(f"  {label}: {r['status']}, {r['wall']:.2f} s wall", file=sys.stderr, flush=True)

    started = datetime.datetime.now(datetime.UTC)
    host = machine()
    start = time.perf_counter()
    sections = [study_substeps(args.duration, progress), study_rates(args.duration, progress),
                study_observer(args.duration, progress)]
    total = time.perf_counter() - start
    base = load_run_config("paper").node("plant")
    duration = args.duration if args.duration else base["duration_s"]
    head = "\n".join([
        "# Step-size and rate study",
        "",
        f"Generated file: `{COMMAND}` regenerates everything above the conclusions marker "
        "(the conclusions are hand-written and kept).",
        f"Generated {started:%Y-%m-%d %H:%M} UTC on {host}; {total:.0f} s in all.",
        "",
        f"Scenario: paper ({duration:g} s, D_i = 2 sin(0.8 t), steps on x_d and y_d, z_d = sin t, "
        "psi_d = sin 0.8t), in-process oracle `quad_bringup.simulator.simulate` (scalar path, message "
        "conversions on), metrics of `quad_common.metrics.compute_metrics` (settling window 2 s; x, y, z "
        "against the prefiltered reference, phi, theta against the filtered desired angles). Defaults under "
        f"study: inner {base['timing.inner_rate_hz']:g} Hz, outer {base['timing.outer_rate_hz']:g} Hz, "
        f"{base['physics_substeps']} RK4 substep per tick. All runs are deterministic; only wall times vary.",
    ])
    body = "\n\n".join([head] + sections) + "\n"
    print(body)
    if not args.no_write:
        write_keeping_conclusions(args.output, body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
