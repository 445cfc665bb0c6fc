"""``quad faults``: the command."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from quad_bringup.faults.catalogue import BY_NAME, FAULTS
from quad_bringup.faults.harness import format_table, run_suite
from quad_bringup.faults.injector import burst, inject


def cmd_faults(args) -> int:
    from quad_bringup.param_tool import ToolError

    if args.action in ("inject", "burst"):
        if not args.run:
            print(f"quad: error: quad faults {args.action} needs the run directory", file=sys.stderr)
            return 2
        try:
            if args.action == "burst":
                print(json.dumps(burst(args.run, int(args.calls), say=lambda text: print(text, flush=True),
                                       wait=sys.stdin.readline)))
            else:
                print(json.dumps(inject(args.run, outsider=args.outsider, flood=args.flood, seconds=args.seconds,
                                        rate_hz=args.rate, say=lambda text: print(text, flush=True))))
        except (ToolError, TimeoutError, OSError, KeyError, ValueError) as err:
            print(f"quad: error: {err}", file=sys.stderr)
            return 2
        return 0
    unknown = [n for n in args.only if n not in BY_NAME]
    if unknown:
        print(f"quad: error: unknown fault(s) {unknown} (known: {', '.join(BY_NAME)})", file=sys.stderr)
        return 2
    chosen = [BY_NAME[n] for n in args.only] if args.only else list(FAULTS)
    runs_dir = Path(args.runs_dir) if args.runs_dir else Path(tempfile.mkdtemp(prefix="quad-faults-"))
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        print(f"quad: error: cannot create {runs_dir}: {err.strerror}", file=sys.stderr)
        return 2
    taken = [f.name for f in chosen if (runs_dir / f.name).exists()]
    if taken:
        print(f"quad: error: {runs_dir} already holds runs {taken}; choose another --runs-dir", file=sys.stderr)
        return 2
    started = time.monotonic()
    results = run_suite(chosen, runs_dir, args.jobs,
                        progress=(lambda text: None) if args.json else
                        (lambda text: print(text, file=sys.stderr, flush=True)))
    if args.json:
        print(json.dumps([r.row() for r in results], indent=2))
    else:
        print(format_table(results))
        for r in results:
            for line in r.problems + ([] if r.ok else r.notes):
                print(f"  {r.fault.name}: {line}")
        print(f"{sum(r.ok for r in results)} of {len(results)} faults ended as expected in "
              f"{time.monotonic() - started:.0f} s; runs in {runs_dir}")
    return 0 if all(r.ok for r in results) else 3


def default_jobs() -> int:
    """The cores and one more, at most 8: a fault waits much of its time (a tool connecting, a process
    stopped, a drain), so one job more than the cores keeps them busy. Measured on 2 cores, the suite of 45:
    341 s with 2 jobs, 259 and 303 s with 3 (docs/faults.md)."""
    return min(8, (os.cpu_count() or 1) + 1)


def _job_count(text: str) -> int:
    try:
        jobs = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if jobs < 1:
        raise argparse.ArgumentTypeError(f"at least 1 fault must run at a time, not {jobs}")
    return jobs


def add_commands(sub) -> None:
    """Register ``quad faults`` on ``quad``'s subparsers."""
    p = sub.add_parser("faults", help="run the fault-injection suite and print a table of outcomes")
    p.add_argument("action", nargs="?", choices=("run", "inject", "burst"), default="run",
                   help="run (default): the suite; inject RUN_DIR: publish bad messages into a running graph")
    p.add_argument("run", nargs="?", default=None, help=argparse.SUPPRESS)
    p.add_argument("calls", nargs="?", default="100", help=argparse.SUPPRESS)
    p.add_argument("--only", action="append", default=[], metavar="FAULT",
                   help=f"run only this fault (repeatable): {', '.join(BY_NAME)}")
    p.add_argument("--runs-dir", default=None, help="where the fault runs go (default: a new temporary directory)")
    p.add_argument("--jobs", type=_job_count, default=default_jobs(),
                   help=f"faults run at the same time (default {default_jobs()}: the cores and one more; "
                        "real-time ones run alone)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--outsider", action="store_true", help="inject: join the run's domain but not its partition")
    p.add_argument("--flood", default=None, help="inject: a flood of this kind (" + ", ".join(
        ("wrench", "odom-nan", "odom-future", "wrench-nan-now")) + ")")
    p.add_argument("--seconds", type=float, default=2.0, help="inject: how long the flood lasts")
    p.add_argument("--rate", type=float, default=1000.0, help="inject: messages per second of the flood")
    p.set_defaults(handler=cmd_faults)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="quad_bringup.faults")
    add_commands(parser.add_subparsers(dest="command", required=False))
    args = parser.parse_args(["faults", *(argv if argv is not None else sys.argv[1:])])
    return args.handler(args)
