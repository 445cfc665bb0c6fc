#!/usr/bin/env python3
"""Every scheme on the two plants (plant.dynamics paper and rotorpy), in-process: status, failure time and
the tracking metrics side by side, as a markdown table (the measurements of docs/plant-models.md).

    scripts/compare_plants.py                                   # the paper scenario, 15 s
    scripts/compare_plants.py --name hover --set 'reference.x.step_values=[0,0,0]' ...
    scripts/compare_plants.py --variants --duration 3           # which RotorPy feature breaks which scheme

Both plants fly the same parameters: a motor lag (``--set plant.rotor.time_constant_s=0.005 --set
disturbance_observer.torque_source=telemetry``) is the same first-order lag on both.
``--variants`` flies RotorPy only, switching its features on one by one: the rigid body alone (no rotor
drag, instantaneous rotors, no rotor inertia), + rotor inertia, + rotor drag, + the 5 ms motor lag of the
rotorpy scenario. Prints figures; asserts nothing. Wall times are this machine's (shared, noisy).
"""

from __future__ import annotations

import argparse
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

from quad_bringup.graph_config import SCHEMES, load_run_config  # noqa: E402
from quad_bringup.simulator import COMPLETED, simulate  # noqa: E402
from quad_common.metrics import (  # noqa: E402
    TRACKED_AXES,
    TrackingBounds,
    compute_metrics,
    tracked_status,
    tracking_verdict,
)

LAG = ["plant.rotor.time_constant_s=0.005", "disturbance_observer.torque_source=telemetry"]
VARIANTS = {
    "rigid body": ["plant.rotorpy.aero=false", "/**.model.rotor_inertia=0"],
    "+ rotor inertia": ["plant.rotorpy.aero=false"],
    "+ rotor drag": [],
    "+ 5 ms motor lag (the rotorpy scenario)": LAG,
}


def fly(scenario: str, scheme: str, overrides: list[str]) -> dict:
    """One in-process run: its status as ``quad run`` reports it (a completed run that lost the reference
    is ``tracking_lost``), the largest Euler rate, and for a run that reached its end the metrics."""
    config = load_run_config(scenario, overrides, scheme=scheme)
    plant = config.node("plant")
    start = time.perf_counter()
    result = simulate(config)
    wall = time.perf_counter() - start
    log = result.log
    row = {"status": result.status, "end_s": result.end_time, "wall_s": wall, "rtf": result.real_time_factor,
           "max_rate": float(np.max(np.abs([log["phi_dot"], log["theta_dot"], log["psi_dot"]])))}
    if result.status == COMPLETED:
        bounds = TrackingBounds.from_params(plant)
        row["status"], _ = tracked_status(result.status, tracking_verdict(log, bounds))
        metrics = compute_metrics(log, settle_s=bounds.settle_s, rotor_speed_max=plant["model.rotor_speed_max"])
        row.update({axis: metrics["tracking"][axis]["rmse"] for axis in TRACKED_AXES})
        row.update({f"obs_{a}": metrics["observer"][a]["rmse"] for a in ("phi", "theta", "psi")})
        row["saturated_s"] = metrics["rotors"]["any"]["time_s"]
    return row


def cell(row: dict, key: str) -> str:
    value = row.get(key, math.nan)
    return "-" if not math.isfinite(value) else f"{value:.4g}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--name", default=None, help="label of the scenario in the output")
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE")
    parser.add_argument("--schemes", nargs="+", default=list(SCHEMES), choices=list(SCHEMES))
    parser.add_argument("--variants", action="store_true", help="RotorPy only, its features one by one")
    args = parser.parse_args(argv)
    base = list(args.set) + ([f"plant.duration_s={args.duration}"] if args.duration else [])
    columns = {f"plant.dynamics={d}": [f"plant.dynamics={d}"] for d in ("paper", "rotorpy")}
    if args.variants:
        columns = {name: ["plant.dynamics=rotorpy", *extra] for name, extra in VARIANTS.items()}
    print(f"scenario {args.name or args.scenario}: {' '.join(base) or '(as shipped)'}\n")
    print("| scheme | plant | status | end [s] | max Euler rate [rad/s] | RMSE x | RMSE y | RMSE z | RMSE phi | "
          "RMSE theta | RMSE psi | observer RMSE phi | rotor at a limit [s] | wall [s] |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for scheme in args.schemes:
        for name, extra in columns.items():
            row = fly(args.scenario, scheme, base + extra)
            print(f"| {scheme} | {name} | {row['status']} | {row['end_s']:.3f} | {row['max_rate']:.3g} | "
                  + " | ".join(cell(row, a) for a in TRACKED_AXES)
                  + f" | {cell(row, 'obs_phi')} | {cell(row, 'saturated_s')} | {row['wall_s']:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
