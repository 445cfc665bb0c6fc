"""``scripts/quad``: the user's entry point.

    quad run [--in-process | --layout NAME|FILE | --compose] [--scenario NAME|FILE] [--params FILE ...]
             [--set NODE.PARAM=VALUE ...] [--run-id ID]
    quad bag info|export|recover RUN_OR_BAG ...      quad plot RUN_OR_BAG ...
    quad replay RUN_OR_BAG [--rate R] [--loop] ...   quad replay --check NODE RUN [--set ...]
    quad param list|get|set|describe NODE ... [--run RUN_DIR]
    quad compare [--schemes S ...] [--in-process] [--duration S] [--out DIR] [--update-docs]
    quad faults [--only FAULT ...]                  (the fault-injection suite, a table of outcomes)
    quad laws [LOOP] [--law NAME]                   (the installed laws, plugins included, and their gains)
    quad distribution check|member DIST [N]         (scenario distributions; quad run --scenario DIST --member N)
    quad study run DIST --scheme S --members N [--scheduler ADDR]   (a study on Dask)
    quad tune SCHEME --distribution DIST --budget N [--out DIR]    (tune gains; quad run --params DIR/SCHEME.yaml)

A run writes ``runs/<run-id>/`` with ``params.yaml`` (the effective parameters of every node) and
``metrics.json``; a graph run adds the bag (see quad_bringup.graph_run).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import traceback

from quad_bringup.distribution import add_commands as add_distribution_commands
from quad_bringup.faults import add_commands as add_fault_commands
from quad_bringup.graph_config import SCHEMES
from quad_bringup.live import add_live_options
from quad_bringup.param_tool import add_commands as add_param_commands
from quad_bringup.run_api import run
from quad_bringup.run_request import DEFAULT_RUNS_DIR, RunRequest
from quad_cli.bag_cli import add_commands as add_bag_commands
from quad_cli.laws_cli import add_commands as add_laws_commands
from quad_common.errors import QuadError
from quad_common.params import ParameterError
from quad_studies.compare import add_commands as add_compare_commands
from quad_studies.member_study import add_commands as add_study_commands
from quad_studies.tune import add_commands as add_tune_commands


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error: ``quad run: error: ... (see quad run --help)``, exit 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def run_request_from_args(args) -> RunRequest:
    """The RunRequest of ``quad run``'s parsed command line."""
    return RunRequest(scenario=args.scenario, member=args.member, scheme=args.scheme, params=tuple(args.params),
                      overrides=tuple(args.set), duration_s=args.duration, run_id=args.run_id, runs_dir=args.runs_dir,
                      in_process=args.in_process, realtime=args.realtime, layout=args.layout, compose=args.compose,
                      priority=args.priority, network=args.network, live=args.live, live_port=args.live_port,
                      live_rate=args.live_rate, quiet=args.quiet)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="quad", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly a scenario and record it")
    run.add_argument("--in-process", action="store_true", help="run the in-process oracle, not the DDS graph")
    run.add_argument("--scenario", default="paper", help="shipped scenario name or a YAML file (default: paper)")
    run.add_argument("--member", type=int, default=None, metavar="N",
                     help="with a scenario distribution as --scenario: fly its member N (quad distribution)")
    run.add_argument("--scheme", default=None, choices=sorted(SCHEMES),
                     help="controller preset: which law runs in each loop (default: the parameter files', "
                          "i.e. proposed)")
    run.add_argument("--params", action="append", default=[], metavar="FILE",
                     help="a ROS parameter file applied on top of the scenario (e.g. the gains quad tune writes); "
                          "repeatable, in order")
    run.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                     help="override one parameter (value parsed as YAML); repeatable")
    run.add_argument("--duration", type=float, default=None, help="override the scenario's duration [s]")
    run.add_argument("--run-id", default=None, help="name of the run directory (default: timestamp-scenario)")
    run.add_argument("--runs-dir", default=DEFAULT_RUNS_DIR, help="where run directories go")
    run.add_argument("--realtime", action="store_true",
                     help="graph paced by the wall clock (nobody waits) instead of lockstep")
    run.add_argument("--layout", default=None, metavar="NAME|FILE",
                     help="which nodes share an OS process (graph.layout): per-node (default), composed, loops, "
                          "vehicle, or a YAML file of groups (docs/architecture.md, 'Process layouts')")
    run.add_argument("--compose", action="store_true",
                     help="layout composed: every graph node and the recorder in one process under one executor "
                          "(a component container), still over DDS")
    run.add_argument("--priority", type=int, default=None, metavar="N",
                     help="run every process of the graph at SCHED_FIFO priority N (graph.priority; root or "
                          "CAP_SYS_NICE): real time on a loaded machine")
    run.add_argument("--network", action="store_true",
                     help="let DDS discovery leave this machine (default: loopback only)")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    add_live_options(run)
    add_bag_commands(sub)
    add_param_commands(sub)
    add_compare_commands(sub)
    add_distribution_commands(sub)
    add_study_commands(sub)
    add_tune_commands(sub)
    add_fault_commands(sub)
    add_laws_commands(sub)
    return parser


def main(argv=None) -> int:
    """Run one command; every error becomes one line on stderr and an exit code (README, "Exit codes")."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as done:  # --help, or a usage error argparse has printed already
        return int(done.code or 0)
    try:
        check_rmw_environment()
        if hasattr(args, "handler"):  # the bag, plot, replay, param, compare and faults commands
            return args.handler(args)
        return run(run_request_from_args(args)).exit_code
    except (ParameterError, QuadError) as err:
        print(f"quad: error: {err}", file=sys.stderr)
    except KeyboardInterrupt:
        print("quad: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (quad param list | head): nothing to say to it
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as err:
        where = f": {err.filename}" if err.filename else ""
        print(f"quad: error: {err.strerror or err}{where}", file=sys.stderr)
    except Exception as err:  # a bug: one line here, the traceback in a file
        if _ros_shut_down(err):
            print("quad: interrupted (a signal shut ROS down while the command waited on it)", file=sys.stderr)
            return 130
        print(f"quad: error: internal error {type(err).__name__}: {err} (traceback in {_save_traceback()})",
              file=sys.stderr)
    return 2


def _ros_shut_down(err: Exception) -> bool:
    """rclpy answers SIGINT and SIGTERM by shutting its context down; a tool waiting on the graph then fails
    with RCLError ("context is invalid") or ExternalShutdownException: an interruption, not a bug."""
    if "rclpy" not in sys.modules:
        return False
    import rclpy
    from rclpy.executors import ExternalShutdownException

    return isinstance(err, ExternalShutdownException) or (not rclpy.ok() and "context" in str(err))


def check_rmw_environment() -> None:
    """rcl ends the process (exit 102) at ``import rclpy`` when RMW_IMPLEMENTATION names an RMW that is not
    installed; refuse before that with a message. Only rmw_fastrtps_cpp ships with the PyPI wheels."""
    from quad_bringup.dds import installed_rmw_implementations

    wanted = os.environ.get("RMW_IMPLEMENTATION")
    installed = installed_rmw_implementations()
    if wanted and installed and wanted not in installed:
        raise QuadError(f"RMW_IMPLEMENTATION={wanted} is not installed (installed: {', '.join(installed)}); "
                        f"unset it or set RMW_IMPLEMENTATION={installed[0]}")


def _save_traceback() -> str:
    fd, path = tempfile.mkstemp(prefix="quad-error-", suffix=".log")
    with os.fdopen(fd, "w") as f:
        f.write(traceback.format_exc())
    return path


if __name__ == "__main__":
    # ``python -m quad_cli.cli`` runs this file as __main__; go through the imported module instead, so
    # there is one copy of it (and of everything it defines) in the process.
    from quad_cli import cli as _cli

    sys.exit(_cli.main())
