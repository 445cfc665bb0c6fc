"""``quad compare``: the paper's comparison (its Figs. 3-7) of every scheme on one scenario.

    quad compare [--schemes S ...] [--in-process] [--scenario NAME|FILE] [--duration S] [--out DIR]
                 [--update-docs] [--docs-dir DIR] [--quiet]

Each scheme (:data:`quad_bringup.graph_config.SCHEMES`) flies the scenario in a run directory of its own
under one comparison directory::

    <out>/graph/<scheme>/        the graph run (run_api.run: one process per node, recorded)
    <out>/in-process/<scheme>/   the in-process oracle (run_api.run_in_process) plus its signal log, signals.npz
    <out>/figures/*.png          Figs. 3-7 and the observer, every scheme overlaid (plots.plot_overlay)
    <out>/comparison.md          the metrics table (the section ``--update-docs`` writes into results.md)
    <out>/comparison.json        every run's status and metrics, and the oracle check

A graph comparison also flies the oracle (0.5 s a scheme) and asserts that each scheme's metrics are
identical in both, which the lockstep graph guarantees (docs/architecture.md, "Determinism"); a
difference is an error, named by scheme and metric. Figures and the table come from the recorded runs:
the bags of a graph comparison, the oracle's ``signals.npz`` and ``metrics.json`` files with
``--in-process``; never from values held in memory.

``--update-docs`` copies the figures to ``docs/figures/`` and replaces the generated section of
``docs/results.md`` (between :data:`BEGIN_MARKER` and :data:`END_MARKER`; appended when the file has
neither) in place. The markers are checked before any run starts, and nothing in docs/ is written unless
every run reached its end (completed or tracking_lost), lost no message and matched its oracle.

Exit codes: 0 done; 2 bad input (unknown scheme, existing output directory, bad markers), nothing run;
3 a run did not reach its end, lost messages or differed from its oracle (what completed is still
plotted). A run that reached its end but lost track (``tracking_lost``) is a result, not a failure: it
is plotted, tabled and counted in the section's tracking verdict line.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import shutil
import sys
import time
from collections.abc import Mapping
from pathlib import Path

from quad_bringup.graph_config import SCHEMES
from quad_bringup.run_api import run
from quad_bringup.run_request import RunRequest
from quad_common.errors import RunDirectoryError
from quad_common.metrics import FLOWN, TRACKING_LOST
from quad_studies.results_doc import (
    DOCS_DIR,
    RESULTS_FILE,
    CompareError,
    commit_description,
    markdown_table,
    replace_section,
    write_atomically,
)

FIGURES_SUBDIR = "figures"
GRAPH, IN_PROCESS = "graph", "in-process"
# The metric groups that must agree between a graph run and its oracle, and that the table shows.
COMPARED_GROUPS = ("tracking", "control", "observer", "rotors")
SCHEME_LABELS = {"proposed": "proposed (ADIFTSMC / RBFNNBC / FDO-NFTSMC)", "ab-abftsmc": "AB / ABFTSMC [40]",
                 "ismc-bsmc": "ISMC / BSMC [45]", "pid": "PID (PX4-style)"}


# --- the metrics table ---------------------------------------------------------------------------------


def format_value(value) -> str:
    """4 significant digits (3 below 1e-3 and from 1e3); ``-`` for a missing value (never settled)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.3g}" if abs(value) < 1e-3 or abs(value) >= 1e3 else f"{value:.4g}"


# (group, item, metric, label) rows of the table; lower is better on every one of them.
TABLE_ROWS = (
    *[("tracking", a, "rmse", f"RMSE {a} [{u}]") for a, u in
      (("x", "m"), ("y", "m"), ("z", "m"), ("phi", "rad"), ("theta", "rad"), ("psi", "rad"))],
    *[("tracking", a, "max_abs", f"max \\|e_{a}\\| [{u}]") for a, u in
      (("x", "m"), ("y", "m"), ("z", "m"), ("phi", "rad"), ("theta", "rad"), ("psi", "rad"))],
    *[("tracking", a, "settling_time_s", f"settling {a} [s]") for a in ("x", "y", "z", "phi", "theta", "psi")],
    *[("control", u, "rms", f"RMS {u} [{unit}]") for u, unit in
      (("u1", "N"), ("u2", "N"), ("u3", "N"), ("u4", "N m"))],
    *[("control", u, "chattering", f"chattering {u} [1/s]") for u in ("u1", "u2", "u3", "u4")],
    *[("observer", a, "rmse", f"observer RMSE {a} [rad/s^2]") for a in ("phi", "theta", "psi")],
    ("rotors", "any", "time_s", "time with a rotor at a limit [s]"),
)


def comparison_table(metrics: Mapping[str, Mapping]) -> str:
    """One column per scheme (in the given order), one row per metric of :data:`TABLE_ROWS`; the lowest
    value of a row is bold, and so is any value that prints the same (a settling time of None, i.e. never
    settled, prints ``-`` and counts as the worst)."""
    schemes = list(metrics)
    rows = []
    for group, item, name, label in TABLE_ROWS:
        values = [((metrics[s].get(group) or {}).get(item) or {}).get(name) for s in schemes]  # "-" if absent
        finite = [v for v in values if v is not None and math.isfinite(v)]
        best = format_value(min(finite)) if len(finite) > 1 else None
        cells = [format_value(v) for v in values]
        rows.append([label] + [f"**{c}**" if c == best else c for c in cells])
    return markdown_table(["metric"] + schemes, rows)


# --- the oracle check ----------------------------------------------------------------------------------


def metric_differences(graph: Mapping, oracle: Mapping) -> list[str]:
    """Every metric of :data:`COMPARED_GROUPS` that differs between two runs' metrics (exact equality:
    the lockstep graph is bit-identical to the oracle), as 'group.item.metric: a != b'."""
    out = []
    for group in COMPARED_GROUPS:
        a_group, b_group = graph.get(group) or {}, oracle.get(group) or {}
        for item in sorted(set(a_group) | set(b_group)):
            a, b = a_group.get(item) or {}, b_group.get(item) or {}
            for name in sorted(set(a) | set(b)):
                if a.get(name) != b.get(name):
                    out.append(f"{group}.{item}.{name}: graph {a.get(name)!r} != oracle {b.get(name)!r}")
    return out


# --- running the schemes -------------------------------------------------------------------------------


def _run_request(args, scheme: str, runs_dir: Path, mode: str = GRAPH) -> RunRequest:
    """What ``quad run`` would fly for this scheme (the same overrides, so params.yaml says it all)."""
    return RunRequest(scenario=args.scenario, scheme=scheme, duration_s=args.duration, run_id=scheme,
                      runs_dir=str(runs_dir), in_process=mode == IN_PROCESS, quiet=True)


def _run_scheme(args, scheme: str, out: Path, mode: str) -> dict:
    runs_dir = out / mode
    started = time.monotonic()
    code = run(_run_request(args, scheme, runs_dir, mode)).exit_code
    run_dir = runs_dir / scheme
    try:
        metrics = json.loads((run_dir / "metrics.json").read_text())
    except (OSError, ValueError):
        metrics = {}
    # A run that lost track flew to its end: its figures and metrics count (its status says it lost track).
    ok = metrics.get("exit_status") in FLOWN and all(g in metrics for g in COMPARED_GROUPS)
    return {"scheme": scheme, "mode": mode, "run_dir": str(run_dir), "exit_code": code, "ok": ok,
            "status": metrics.get("exit_status", "no metrics.json"), "messages_lost": metrics.get("messages_lost"),
            "real_time_factor": metrics.get("real_time_factor"), "ticks": metrics.get("ticks"),
            "wall_s": time.monotonic() - started, "metrics": {g: metrics.get(g) for g in COMPARED_GROUPS},
            "detail": metrics.get("detail", "")}


def _plot_source(run: Mapping) -> Path:
    run_dir = Path(run["run_dir"])
    return run_dir if run["mode"] == GRAPH else run_dir / "signals.npz"


def _section(args, runs: list[dict], oracle_check: dict | None, figures: list[Path], figure_prefix: str) -> str:
    mode = IN_PROCESS if args.in_process else GRAPH
    command = "scripts/quad compare" + (" --in-process" if args.in_process else "") + \
        (f" --schemes {' '.join(args.schemes)}" if list(args.schemes) != list(SCHEMES) else "") + \
        (f" --scenario {args.scenario}" if args.scenario != "paper" else "") + \
        (f" --duration {args.duration:g}" if args.duration is not None else "") + " --update-docs"
    lines = [
        "### Generated comparison",
        "",
        f"Generated by `{command}` on {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC at commit "
        f"`{commit_description()}`. Scenario `{args.scenario}`"
        + (f", {args.duration:g} s" if args.duration is not None else "") + "; "
        + ("every scheme flew the graph (one process per node, lockstep, recorded) and the in-process oracle. "
           "Figures and table come from the bags." if mode == GRAPH else
           "every scheme flew the in-process oracle. Figures and table come from its signal logs."),
        "",
        markdown_table(["scheme", "laws", "run", "status", "ticks", "messages lost", "real-time factor"],
                       [[r["scheme"], SCHEME_LABELS.get(r["scheme"], r["scheme"]), r["mode"], r["status"],
                         str(r["ticks"]), "-" if r["messages_lost"] is None else str(r["messages_lost"]),
                         "-" if r["real_time_factor"] is None else f"{r['real_time_factor']:.2f}"] for r in runs]),
        "",
    ]
    lost = [r for r in runs if r["status"] == TRACKING_LOST]
    lines += [f"Tracking verdict (`graph.tracking.*`): {len(runs) - len(lost)} of {len(runs)} runs tracked"
              + ("" if not lost else "; lost: " + "; ".join(f"{r['scheme']}, {r['detail']}" for r in lost)) + ".", ""]
    if oracle_check is not None:
        same = [s for s, d in oracle_check.items() if not d]
        lines += [f"Graph against oracle: the metrics of {len(same)} of {len(oracle_check)} schemes are identical "
                  "(every value of the table and of metrics.json compared exactly).", ""]
    ok_runs = {r["scheme"]: r["metrics"] for r in runs if r["ok"] and r["mode"] == mode}
    lines += ["Metrics after the 2 s settling window (definitions above; the best value of each row in bold; "
              "`-`: never settled):", "", comparison_table(ok_runs), ""]
    for path in figures:
        lines += [f"![{path.stem}]({figure_prefix}{path.name})", ""]
    return "\n".join(lines)


def cmd_compare(args) -> int:
    if args.distribution is not None:
        from quad_studies.held_out import cmd_held_out

        return cmd_held_out(args)
    if args.members is not None:
        print("quad: error: --members needs --distribution", file=sys.stderr)
        return 2
    from quad_common.params import ParameterError

    try:
        schemes, out, results_path = _checked_input(args)
    except (CompareError, ParameterError) as err:
        print(f"quad: error: {err}", file=sys.stderr)
        return 2

    out.mkdir(parents=True, exist_ok=True)
    mode = IN_PROCESS if args.in_process else GRAPH
    try:
        runs, interrupted = _fly_schemes(args, schemes, out)
    except RunDirectoryError as err:  # only if someone else writes into <out> meanwhile
        print(f"quad: error: {err}", file=sys.stderr)
        return 2
    oracle_check = None if args.in_process else _oracle_check(runs, schemes)
    shown = [r for r in runs if r["mode"] == mode]
    failed = [r for r in runs if not r["ok"] or (r["mode"] == GRAPH and r["messages_lost"])]
    mismatched = {s: d for s, d in (oracle_check or {}).items() if d}
    figures = _figures(args, shown, out, mode, failed)
    section = _section(args, shown, oracle_check, figures, f"{FIGURES_SUBDIR}/")
    write_atomically(out / "comparison.md", section + "\n")
    write_atomically(out / "comparison.json", json.dumps(
        {"schemes": schemes, "mode": mode, "scenario": args.scenario, "duration_s": args.duration, "runs": runs,
         "oracle_check": oracle_check}, indent=2, default=str) + "\n")
    print(section)
    for r in failed:
        print(f"quad compare: {r['scheme']} ({r['mode']}) did not complete cleanly: {r['status']}", file=sys.stderr)
    for s, diffs in mismatched.items():
        print(f"quad compare: {s}: graph and oracle differ: {'; '.join(diffs[:5])}", file=sys.stderr)
    if failed or mismatched or interrupted:
        if args.update_docs:
            print("quad compare: docs/ left unchanged", file=sys.stderr)
        return 3
    if args.update_docs:
        _update_docs(results_path, figures, section)
    print(f"quad compare: wrote {out}", file=sys.stderr)
    return 0


def _checked_input(args) -> tuple[list[str], Path, Path]:
    """(schemes, comparison directory, results.md) of a valid command line; raises CompareError or
    ParameterError before anything flies."""
    schemes = list(args.schemes)
    if len(set(schemes)) != len(schemes):
        raise CompareError(f"--schemes names a scheme twice: {' '.join(schemes)}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise CompareError(f"--duration must be a positive number of seconds, got {args.duration!r}")
    out = Path(args.out) if args.out else Path("runs") / (time.strftime("%Y%m%d-%H%M%S") + "-compare")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CompareError(f"output directory {out} exists and is not an empty directory; choose another --out")
    results_path = Path(args.docs_dir) / RESULTS_FILE
    if args.update_docs:  # check before flying anything: a bad file must not cost the runs
        if not results_path.is_file():
            raise CompareError(f"--update-docs: {results_path} does not exist")
        replace_section(results_path.read_text(), "")
    for scheme in schemes:  # validates scenario, duration and scheme before anything starts
        _run_request(args, scheme, out).load_config()
    return schemes, out, results_path


def _fly_schemes(args, schemes: list[str], out: Path) -> tuple[list[dict], bool]:
    """Every scheme in every mode; (the runs, whether a Ctrl-C cut it short: the runs that ended are kept)."""
    modes = [IN_PROCESS] if args.in_process else [GRAPH, IN_PROCESS]
    runs: list[dict] = []
    try:
        for scheme in schemes:
            for m in modes:
                if not args.quiet:
                    print(f"quad compare: {scheme} ({m})", file=sys.stderr, flush=True)
                runs.append(_run_scheme(args, scheme, out, m))
                if runs[-1]["status"] == "interrupted":  # run_graph stopped its graph on Ctrl-C
                    raise KeyboardInterrupt
    except KeyboardInterrupt:
        print("\nquad compare: interrupted; reporting the runs that ended", file=sys.stderr)
        return runs, True
    return runs, False


def _oracle_check(runs: list[dict], schemes: list[str]) -> dict[str, list[str]]:
    """Per scheme, the metrics its graph run and its oracle run disagree on (exactly)."""
    by = {(r["scheme"], r["mode"]): r for r in runs}
    none = {"ok": False}
    return {s: (metric_differences(by[s, GRAPH]["metrics"], by[s, IN_PROCESS]["metrics"])
                if by.get((s, GRAPH), none)["ok"] and by.get((s, IN_PROCESS), none)["ok"]
                else ["a run did not complete"])
            for s in schemes}


def _figures(args, shown: list[dict], out: Path, mode: str, failed: list[dict]) -> list[Path]:
    """The overlaid figures of the runs that flew (a plotting error is added to ``failed``)."""
    from quad_recording.bag_tools import BagError
    from quad_studies.plots import plot_overlay

    plotted = [r for r in shown if r["ok"]]
    if not plotted:
        return []
    try:
        return plot_overlay([_plot_source(r) for r in plotted], out / "figures", labels=[r["scheme"] for r in plotted],
                            dpi=args.dpi)
    except BagError as err:
        print(f"quad: error: cannot plot the runs: {err}", file=sys.stderr)
        failed.append({"scheme": "figures", "mode": mode, "status": str(err)})
        return []


def _update_docs(results_path: Path, figures: list[Path], section: str) -> None:
    figure_dir = results_path.parent / FIGURES_SUBDIR
    figure_dir.mkdir(parents=True, exist_ok=True)
    for path in figures:
        shutil.copyfile(path, figure_dir / path.name)
    write_atomically(results_path, replace_section(results_path.read_text(), section))
    print(f"quad compare: wrote {results_path} and {len(figures)} figures in {figure_dir}", file=sys.stderr)


def add_commands(subparsers) -> None:
    """Register ``compare`` on ``quad``'s subparsers."""
    p = subparsers.add_parser("compare", help="every scheme on one scenario: Figs. 3-7 overlaid and a metrics table",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--schemes", nargs="+", default=list(SCHEMES), choices=list(SCHEMES), metavar="SCHEME",
                   help=f"schemes to fly, in this order ({', '.join(SCHEMES)})")
    p.add_argument("--in-process", action="store_true",
                   help="fly the in-process oracle only (fast; no bags, no graph-against-oracle check)")
    p.add_argument("--scenario", default="paper", help="shipped scenario name or a YAML file")
    p.add_argument("--duration", type=float, default=None, help="override the scenario's duration [s]")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="comparison directory (must not exist or be empty; default runs/<timestamp>-compare)")
    p.add_argument("--update-docs", action="store_true",
                   help="copy the figures to DOCS_DIR/figures and rewrite the generated section of "
                        "DOCS_DIR/results.md (only when every run reached its end and matched its oracle)")
    p.add_argument("--docs-dir", default=str(DOCS_DIR), help="where results.md and figures/ are")
    p.add_argument("--dpi", type=int, default=100, help="resolution of the PNG figures")
    held = p.add_argument_group("held-out evaluation (quad_studies.held_out): every scheme with its shipped and its "
                                "distribution-tuned gains on the members of a test distribution")
    held.add_argument("--distribution", default=None, metavar="FILE", help="the test distribution (YAML)")
    held.add_argument("--members", type=int, default=None, help="members 0..N-1 of it (with --distribution)")
    held.add_argument("--tuned", default=None, metavar="DIR",
                      help="where the tuned gains files SCHEME.yaml are (default: the shipped src/quad_bringup/tuned)")
    held.add_argument("--scheduler", default=None, metavar="ADDR",
                      help="with --distribution: 'local' (a LocalCluster) or tcp://HOST:PORT; default: in this "
                           "process (as --in-process)")
    held.add_argument("--workers", type=int, default=None, help="LocalCluster workers")
    p.add_argument("--quiet", action="store_true", help="no per-run progress lines")
    p.set_defaults(handler=cmd_compare)
