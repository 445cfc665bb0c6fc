#!/usr/bin/env python3
"""Fair tuning of the baseline schemes on the paper scenario: the same search, the same budget each.

Schemes (implementation notes sec. 7; none uses the disturbance observer, as in their papers):

* ``ab-abftsmc``: adaptive backstepping (AB, after [40]) on x, y, z; ABFTSMC (after [40]) on attitude;
* ``ismc-bsmc``: integral SMC (after [45]) on x, y, z; backstepping SMC (after [45]) on attitude;
* ``pid``: PX4-style cascaded PID on x, y, z and on attitude.

The proposed scheme (ADIFTSMC + RBFNNBC + FDO-NFTSMC) flies the gains of the paper's Table 1 as shipped
(the gains dataclasses' defaults, with the unstated values the notes chose) and is not tuned; it is run once, as the
reference of the comparison and of the chattering penalty.

Search. Each scheme tunes 9 coordinates: 3 key gains per law (altitude, position, attitude). A
coordinate is a common multiplier 2^k on the gain's start vector (so x and y, or roll/pitch/yaw, keep
their start ratios), with k in [-4, 4]. Start values: the gains dataclasses' defaults (sources: notes
sec. 7, PX4 defaults; see the baselines modules), every other value of the law's section too, so the
search does not depend on what the YAML files hold. Method: compass (coordinate) search: for each
coordinate in turn try k + step, then k - step, accept the first that lowers the objective by at least
0.5 % (so that flat directions do not eat the budget); after a sweep without improvement halve the
step (start 1, i.e. a factor 2; smallest 1/8). Budget: BUDGET simulations per scheme (the start point
included; a cached point or one the parameter rules refuse costs nothing); the search stops when the
budget or the smallest step is exhausted.

Objective (lower is better), on the 15 s paper scenario with the metrics of quad_common.metrics
(errors after the 2 s settling window):

    J = sum over x, y, z of RMSE / 0.01 m + sum over phi, theta, psi of RMSE / 0.01 rad
        + sum over u1..u4 of max(0, chattering_u / chattering_u(proposed) - 2)

i.e. RMSE in units of 1 cm / 0.01 rad, plus a penalty once an input's chattering (total variation per
second) exceeds twice the proposed scheme's. A failed run (a limit broken, a non-finite command) scores
infinity.

Output: the chosen gains, before/after tables, the comparison of the four schemes and a robustness check
of the chosen gains (the same scenario with mass/inertia mismatch: reported, not optimised), printed and
written to docs/tuning.md (everything above its conclusions marker; the hand-written conclusions below
it are kept). The tuned values must then be copied into the laws' gains dataclasses (their defaults are the shipped
values; the script checks and reports whether they hold them).

    .venv/bin/python scripts/tune_baselines.py             # tune, regenerate docs/tuning.md (~3-5 min)
    .venv/bin/python scripts/tune_baselines.py --jobs 2    # the three schemes in parallel processes
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import math
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

try:
    import quad_bringup  # noqa: F401
except ImportError:  # not run from the project venv: use the source tree
    sys.path[:0] = [str(p) for p in sorted((REPO / "src").glob("*/")) if (p / "setup.py").is_file()]

import numpy as np  # noqa: E402
from generated_doc import write_keeping_conclusions  # noqa: E402  (beside this script)

from quad_altitude_ctrl.baselines import AltitudeABGains, AltitudeISMCGains, AltitudePIDGains  # noqa: E402
from quad_attitude_ctrl.baselines import ABFTSMCGains, AttitudePIDGains, BSMCGains  # noqa: E402
from quad_bringup.graph_config import load_run_config  # noqa: E402
from quad_bringup.simulator import COMPLETED, simulate  # noqa: E402
from quad_common.metrics import compute_metrics  # noqa: E402
from quad_common.params import ParameterError  # noqa: E402
from quad_position_ctrl.baselines import PositionABGains, PositionISMCGains, PositionPIDGains  # noqa: E402

COMMAND = ".venv/bin/python scripts/tune_baselines.py"
BUDGET = 100  # simulations per scheme
STEP_START, STEP_MIN, K_BOUND = 1.0, 0.125, 4.0
MIN_GAIN = 0.005  # a trial must lower J by at least 0.5 % to be accepted (flat directions eat no budget)
AXES = ("x", "y", "z", "phi", "theta", "psi")
SCALE = {"x": 0.01, "y": 0.01, "z": 0.01, "phi": 0.01, "theta": 0.01, "psi": 0.01}  # m, rad
INPUTS = ("u1", "u2", "u3", "u4")
CHATTER_FREE = 2.0  # chattering up to this multiple of the proposed scheme's costs nothing
# Robustness check of the chosen gains (reported, not part of the objective): the paper scenario with the
# plant's true parameters off the controllers' nominal model.
ROBUSTNESS = (
    ("inertia x1.15", ["plant.uncertainty.inertia_scale=1.15"]),
    ("mass x0.85", ["plant.uncertainty.mass_scale=0.85"]),
    ("mass, inertia x1.3", ["plant.uncertainty.mass_scale=1.3", "plant.uncertainty.inertia_scale=1.3"]),
)

ALT, POS, ATT = "altitude_controller", "position_controller", "attitude_controller"


@dataclasses.dataclass(frozen=True)
class Scheme:
    name: str
    description: str
    laws: dict  # node -> (law name, gains dataclass)
    tuned: tuple  # (node, parameter) coordinates
    observer: bool = False

    def law_overrides(self) -> list[str]:
        out = [f"{node}.controller={law}" for node, (law, _) in self.laws.items()]
        out.append(f"{ATT}.use_observer={'true' if self.observer else 'false'}")
        return out

    def start_values(self) -> dict:
        """(node, parameter) -> start value, for every field of every law's gains dataclass."""
        out = {}
        for node, (law, gains_cls) in self.laws.items():
            for f in dataclasses.fields(gains_cls):
                value = f.default
                out[(node, f"{law}.{f.name}")] = list(value) if isinstance(value, tuple) else value
        return out


SCHEMES = (
    Scheme("ab-abftsmc", "AB [40] on x, y, z; ABFTSMC [40] on attitude; no observer",
           {ALT: ("ab", AltitudeABGains), POS: ("ab", PositionABGains), ATT: ("abftsmc", ABFTSMCGains)},
           ((ALT, "ab.c1"), (ALT, "ab.c2_initial"), (ALT, "ab.adaptation_rate"),
            (POS, "ab.c1"), (POS, "ab.c2_initial"), (POS, "ab.adaptation_rate"),
            (ATT, "abftsmc.alpha"), (ATT, "abftsmc.initial_gain"), (ATT, "abftsmc.adaptation_rate"))),
    Scheme("ismc-bsmc", "ISMC [45] on x, y, z; BSMC [45] on attitude; no observer",
           {ALT: ("ismc", AltitudeISMCGains), POS: ("ismc", PositionISMCGains), ATT: ("bsmc", BSMCGains)},
           ((ALT, "ismc.k1"), (ALT, "ismc.k3"), (ALT, "ismc.k4"),
            (POS, "ismc.k1"), (POS, "ismc.k3"), (POS, "ismc.k4"),
            (ATT, "bsmc.c1"), (ATT, "bsmc.k"), (ATT, "bsmc.eta_s"))),
    Scheme("pid", "PX4-style cascaded PID on x, y, z and attitude; no observer",
           {ALT: ("pid", AltitudePIDGains), POS: ("pid", PositionPIDGains), ATT: ("pid", AttitudePIDGains)},
           ((ALT, "pid.position_gain"), (ALT, "pid.velocity_gain"), (ALT, "pid.velocity_integral_gain"),
            (POS, "pid.position_gain"), (POS, "pid.velocity_gain"), (POS, "pid.velocity_integral_gain"),
            (ATT, "pid.angle_gain"), (ATT, "pid.rate_gain"), (ATT, "pid.rate_integral_gain"))),
)
SCHEME_BY_NAME = {s.name: s for s in SCHEMES}


def _yaml(value) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_yaml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _scaled(value, k: float):
    factor = 2.0**k
    if isinstance(value, list):
        return [_round(v * factor) for v in value]
    return _round(value * factor)


def _round(v: float) -> float:
    return float(f"{v:.4g}")  # 4 significant digits: what goes into the YAML files


def values_at(scheme: Scheme, k: dict) -> dict:
    """(node, parameter) -> value for the multipliers ``k`` (coordinate -> log2 multiplier)."""
    values = scheme.start_values()
    for coord, kk in k.items():
        if kk != 0.0:
            values[coord] = _scaled(values[coord], kk)
    return values


def overrides_for(values: dict) -> list[str]:
    return [f"{node}.{param}={_yaml(v)}" for (node, param), v in values.items()]


def run(overrides: list[str]) -> dict:
    """One paper-scenario simulation; metrics, status and wall time. Raises ParameterError if refused."""
    config = load_run_config("paper", overrides)
    start = time.perf_counter()
    result = simulate(config)
    wall = time.perf_counter() - start
    metrics = compute_metrics(result.log) if result.ticks > 1 else None
    return {"status": result.status, "metrics": metrics, "wall": wall, "end_time": result.end_time}


def objective(r: dict, chatter_ref: dict) -> tuple[float, float, float]:
    """(J, RMSE part, chattering penalty)."""
    if r["status"] != COMPLETED or r["metrics"] is None:
        return math.inf, math.inf, math.inf
    tracking, control = r["metrics"]["tracking"], r["metrics"]["control"]
    errors = sum(tracking[a]["rmse"] / SCALE[a] for a in AXES)
    penalty = sum(max(0.0, control[u]["chattering"] / chatter_ref[u] - CHATTER_FREE) for u in INPUTS)
    total = errors + penalty
    return (total if math.isfinite(total) else math.inf), errors, penalty


def tune(scheme: Scheme, chatter_ref: dict, budget: int = BUDGET, log=None) -> dict:
    """Compass search over the scheme's coordinates; returns the history and the best point."""
    base = scheme.law_overrides()
    cache: dict[tuple, tuple] = {}
    history = []
    runs = 0
    wall = 0.0

    def evaluate(k: dict):
        nonlocal runs, wall
        key = tuple(k[c] for c in scheme.tuned)
        if key in cache:
            return cache[key]
        values = values_at(scheme, k)
        try:
            r = run(base + overrides_for(values))
        except ParameterError as err:  # a rule refuses the point: skipped, no simulation, no cost
            cache[key] = (math.inf, None, str(err))
            return cache[key]
        runs += 1
        wall += r["wall"]
        j = objective(r, chatter_ref)
        cache[key] = (j[0], r, None)
        history.append({"run": runs, "k": dict(k), "J": j[0], "errors": j[1], "penalty": j[2], "status": r["status"]})
        if log:
            log(f"{scheme.name:>10} run {runs:3d}  J {j[0]:9.4g}  ({j[1]:.4g} + {j[2]:.3g})  {r['status']}")
        return cache[key]

    k = {c: 0.0 for c in scheme.tuned}
    best, best_r, _ = evaluate(k)
    start_j, start_r = best, best_r
    step = STEP_START
    while runs < budget and step >= STEP_MIN:
        improved = False
        for coord in scheme.tuned:
            for direction in (1.0, -1.0):
                if runs >= budget:
                    break
                trial = dict(k)
                trial[coord] = k[coord] + direction * step
                if abs(trial[coord]) > K_BOUND:
                    continue
                j, r, _ = evaluate(trial)
                if j < best * (1.0 - MIN_GAIN):
                    k, best, best_r, improved = trial, j, r, True
                    break
        if not improved:
            step /= 2.0
    return {"scheme": scheme.name, "k": k, "J": best, "result": best_r, "start_J": start_j, "start_result": start_r,
            "runs": runs, "wall": wall, "history": history, "final_step": step,
            "values": values_at(scheme, k), "start_values": scheme.start_values()}


# --- Reporting ---------------------------------------------------------------------------------------


def g(v: float, digits: int = 3) -> str:
    return f"{v:.{digits}g}" if isinstance(v, (int, float)) and math.isfinite(v) else str(v)


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" if i else "---" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def comparison_rows(results: list[tuple[str, dict, float]]) -> list[list[str]]:
    rows = []
    for label, r, j in results:
        if r is None or r["metrics"] is None:
            rows.append([label, r["status"] if r else "refused"] + ["-"] * 15)
            continue
        tr, c = r["metrics"]["tracking"], r["metrics"]["control"]
        rows.append([label, r["status"], g(j, 4)] + [g(tr[a]["rmse"]) for a in AXES]
                    + [g(c[u]["rms"]) for u in INPUTS] + [g(c[u]["chattering"]) for u in INPUTS])
    return rows


COMPARISON_HEADER = (["scheme", "status", "J"] + [f"RMSE {a}" for a in AXES] + [f"RMS {u}" for u in INPUTS]
                     + [f"chatter {u}" for u in INPUTS])


def yaml_check(outcomes: list[dict]) -> list[str]:
    """Which tuned values the shipped config files do not hold (empty: in sync)."""
    config = load_run_config("paper")
    diffs = []
    for o in outcomes:
        for (node, param), value in o["values"].items():
            have = config.node(node)[param]
            same = (np.allclose(have, value, rtol=1e-9, atol=0.0) if isinstance(value, (list, float, int))
                    and not isinstance(value, bool) else have == value)
            if not same:
                diffs.append(f"{node}.{param}: config has {_yaml(have)}, tuned {_yaml(value)}")
    return diffs


def robustness(outcomes: list[dict], chatter_ref: dict) -> list[tuple[str, list[dict]]]:
    """(scheme label, [result per ROBUSTNESS case]) for the proposed scheme and each tuned scheme."""
    rows = [("proposed", [run(case) for _, case in ROBUSTNESS])]
    for o in outcomes:
        base = SCHEME_BY_NAME[o["scheme"]].law_overrides() + overrides_for(o["values"])
        rows.append((o["scheme"], [run(base + case) for _, case in ROBUSTNESS]))
    for _, results in rows:
        for r in results:
            r["J"] = objective(r, chatter_ref)[0]
    return rows


def robustness_table(rows) -> str:
    header = ["scheme"]
    for name, _ in ROBUSTNESS:
        header += [f"{name}: J", "max RMSE x,y,z", "max RMSE phi,theta,psi"]
    body = []
    for label, results in rows:
        row = [label]
        for r in results:
            if r["metrics"] is None or r["status"] != COMPLETED:
                row += [r["status"], "-", "-"]
                continue
            tr = r["metrics"]["tracking"]
            row += [g(r["J"], 4), g(max(tr[a]["rmse"] for a in AXES[:3])), g(max(tr[a]["rmse"] for a in AXES[3:]))]
        body.append(row)
    return table(header, body)


def report(outcomes: list[dict], proposed: dict, proposed_j: tuple, chatter_ref: dict, total_wall: float,
           started, host: str, diffs: list[str], budget: int, robust_rows) -> str:
    parts = [
        "# Fair tuning of the baseline schemes",
        "",
        f"Generated file: `{COMMAND}` regenerates everything above the conclusions marker (the conclusions "
        "are hand-written and kept).",
        f"Generated {started:%Y-%m-%d %H:%M} UTC on {host}; {total_wall:.0f} s in all.",
        "",
        "## Method",
        "",
        "- **Scenario**: the paper's (15 s; D_i = 2 sin(0.8 t) on all six axes; x_d, y_d steps through the "
        "prefilter; z_d = sin t; psi_d = sin 0.8t), flown by the in-process oracle "
        "`quad_bringup.simulator.simulate` (scalar path, message conversions on) with "
        "`load_run_config(\"paper\", overrides)`; the overrides select each scheme's laws and "
        "`attitude_controller.use_observer=false` for every baseline (their papers use no observer).",
        "- **Objective** (lower is better), from `quad_common.metrics.compute_metrics` (errors after the 2 s "
        "settling window; x, y, z against the prefiltered reference, phi, theta against the filtered desired "
        "angles): J = sum of RMSE / 0.01 over x, y, z [m] and phi, theta, psi [rad] + sum over u1..u4 of "
        f"max(0, chattering / chattering of the proposed scheme - {CHATTER_FREE:g}). Chattering is the total "
        "variation of an input per second; the penalty only bites once an input chatters more than "
        f"{CHATTER_FREE:g}x the proposed scheme's. A failed run scores infinity.",
        "- **Search**: compass (coordinate) search on 9 coordinates per scheme, 3 key gains per law. A "
        "coordinate is a common multiplier 2^k on a gain's start vector (x and y, or roll/pitch/yaw, keep the "
        "start ratios), k in [-4, 4]; each coordinate in turn tries k + step then k - step and keeps the "
        f"first improvement of at least {100 * MIN_GAIN:g} % of J; a sweep without improvement halves the "
        "step (1, 1/2, 1/4, 1/8). Values are rounded to 4 significant digits (what the YAML files hold).",
        f"- **Budget**: {budget} simulations per scheme, the start point included (the same for every "
        "scheme; cached points and points the parameter rules refuse cost nothing).",
        "- **Start values**: the gains dataclasses' defaults (`baselines.py` of each controller package: notes "
        "sec. 7 for AB/ABFTSMC/ISMC/BSMC, PX4 defaults for the PID), for every parameter of each law's section, "
        "so the search does not depend on what the YAML files hold. Untuned parameters keep their start "
        "values.",
        "- **Proposed scheme**: Table 1 as the paper gives it (with the unstated values of the shipped "
        "config, docs/paper-notes.md), observer on, **not tuned** (0 runs). The baselines each get "
        f"{budget} runs of tuning on this very scenario, which favours them over the proposed scheme.",
        "",
        "Chattering reference (proposed scheme) [input units / s]: "
        + ", ".join(f"{u} {g(chatter_ref[u])}" for u in INPUTS) + ".",
        "",
        "## Chosen gains",
        "",
    ]
    for o in outcomes:
        scheme = SCHEME_BY_NAME[o["scheme"]]
        rows = []
        for coord in scheme.tuned:
            node, param = coord
            rows.append([f"`{node}.{param}`", _yaml(o["start_values"][coord]), _yaml(o["values"][coord]),
                         g(2.0 ** o["k"][coord], 4)])
        parts += [f"### {scheme.name}: {scheme.description}", "",
                  f"{o['runs']} simulations ({o['wall']:.0f} s), final step {o['final_step']:g}; "
                  f"J {g(o['start_J'], 4)} -> {g(o['J'], 4)}.", "",
                  table(["parameter", "start", "tuned", "multiplier"], rows), ""]
    parts += [
        "## Before / after tuning",
        "",
        "RMSE after 2 s [m, rad]; RMS of the inputs u1 [N], u2, u3 [N], u4 [N m]; chattering = total variation "
        "per second of each input.",
        "",
        table(COMPARISON_HEADER, comparison_rows(
            [(f"{o['scheme']} (start)", o["start_result"], o["start_J"]) for o in outcomes]
            + [(f"{o['scheme']} (tuned)", o["result"], o["J"]) for o in outcomes])),
        "",
        "## Comparison on the paper scenario (tuned baselines, proposed as in Table 1)",
        "",
        table(COMPARISON_HEADER, comparison_rows(
            [("proposed (ADIFTSMC + RBFNNBC + FDO-NFTSMC)", proposed, proposed_j[0])]
            + [(o["scheme"], o["result"], o["J"]) for o in outcomes])),
        "",
        "## Robustness check of the chosen gains (not part of the objective)",
        "",
        "The paper scenario again, with the plant's true mass and inertia off the nominal model the controllers "
        "use (`plant.uncertainty.*`); J as above (chattering reference: the proposed scheme's nominal run). "
        "The search only ever saw the nominal case, so a scheme tuned close to a stability edge shows here.",
        "",
        robustness_table(robust_rows),
        "",
        "## Config files",
        "",
        ("The shipped gains (the defaults of the laws' gains dataclasses, quad_common.gains) are exactly these "
         "tuned values." if not diffs else
         "**The shipped gains do not hold the tuned values** (copy them into the gains dataclasses):\n\n"
         + "\n".join(f"- `{d}`" for d in diffs)),
        "",
        "## Search history",
        "",
        "Objective of every simulation, in order (J; `inf` = failed run):",
        "",
    ]
    for o in outcomes:
        js = " ".join(g(h["J"], 4) for h in o["history"])
        parts += [f"- {o['scheme']}: {js}"]
    return "\n".join(parts) + "\n"


def machine() -> str:
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:
        cpus = os.cpu_count()
    return (f"{platform.machine()}, nproc {cpus}, Python {platform.python_version()}, NumPy {np.__version__}, "
            f"load average {os.getloadavg()[0]:.1f} at start")


def _tune_job(args):
    name, chatter_ref, budget = args
    return tune(SCHEME_BY_NAME[name], chatter_ref, budget,
                log=lambda text: print(text, file=sys.stderr, flush=True))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--schemes", nargs="+", default=[s.name for s in SCHEMES], choices=[s.name for s in SCHEMES])
    parser.add_argument("--budget", type=int, default=BUDGET, help=f"simulations per scheme (default {BUDGET})")
    parser.add_argument("--jobs", type=int, default=1, help="schemes tuned in parallel processes (default 1)")
    parser.add_argument("--output", type=Path, default=REPO / "docs" / "tuning.md")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    if args.budget < 1:
        parser.error("--budget must be >= 1")

    started = datetime.datetime.now(datetime.UTC)
    host = machine()
    t0 = time.perf_counter()
    proposed = run([])
    if proposed["status"] != COMPLETED:
        print(f"the proposed scheme did not complete: {proposed['status']}", file=sys.stderr)
        return 1
    chatter_ref = {u: proposed["metrics"]["control"][u]["chattering"] for u in INPUTS}
    proposed_j = objective(proposed, chatter_ref)
    print(f"proposed (Table 1, not tuned): J {proposed_j[0]:.4g}", file=sys.stderr)

    jobs = [(name, chatter_ref, args.budget) for name in args.schemes]
    if args.jobs > 1:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            outcomes = list(pool.map(_tune_job, jobs))
    else:
        outcomes = [_tune_job(job) for job in jobs]
    robust_rows = robustness(outcomes, chatter_ref)
    total = time.perf_counter() - t0

    for o in outcomes:
        print(f"\n{o['scheme']}: J {o['start_J']:.4g} -> {o['J']:.4g} in {o['runs']} runs", file=sys.stderr)
        for coord in SCHEME_BY_NAME[o["scheme"]].tuned:
            print(f"  {coord[0]}.{coord[1]} = {_yaml(o['values'][coord])}", file=sys.stderr)
    diffs = yaml_check(outcomes)
    body = report(outcomes, proposed, proposed_j, chatter_ref, total, started, host, diffs, args.budget, robust_rows)
    print(body)
    if diffs:
        print("config files out of sync with the tuned values:\n  " + "\n  ".join(diffs), file=sys.stderr)
    if not args.no_write:
        write_keeping_conclusions(args.output, body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
