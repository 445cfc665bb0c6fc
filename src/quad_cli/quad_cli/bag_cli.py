"""``quad bag info | export | recover`` and ``quad plot``: the command-line side of quad_recording.bag_tools.

    quad bag info RUN_OR_BAG [--json]
    quad bag export RUN_OR_BAG --format csv|npz [-o OUT]
    quad bag recover BAG [-o PATH]
    quad plot RUN_OR_BAG [RUN_OR_BAG ...] [-o DIR] [--labels LABEL ...]
    quad replay RUN_OR_BAG [--rate R] [--loop] [--topics T ...] [--clock [HZ]] ...   (quad_recording.replay)
    quad replay --check NODE RUN [--set NODE.PARAM=VALUE ...] [--tolerance TOL]    (quad_bringup.replay_check)

RUN_OR_BAG is a run directory (``runs/<id>``), a bag directory or an ``.mcap`` file (``plot`` also takes an
exported ``.npz``). Each handler returns the exit code: 0 done, 2 bad input (the reason on stderr).
:func:`add_commands` registers them on ``quad``'s subparsers; each parser's ``handler`` default is the
function to call with the parsed arguments. Heavy imports (rosbags, matplotlib) happen in the handlers,
so ``quad run`` does not pay for them.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path


def _fail(err: Exception) -> int:
    print(f"quad: error: {err}", file=sys.stderr)
    return 2


def cmd_bag_info(args) -> int:
    from quad_recording.bag_info import bag_info, format_info
    from quad_recording.bag_tools import BagError

    try:
        info = bag_info(args.path)
    except BagError as err:
        return _fail(err)
    print(json.dumps(info, indent=2) if args.json else format_info(info))
    return 0


def cmd_bag_export(args) -> int:
    from quad_recording.bag_export import export
    from quad_recording.bag_tools import BagError

    try:
        report = export(args.path, args.output, args.format)
    except BagError as err:
        return _fail(err)
    for warning in report["warnings"]:
        print(f"quad: warning: {warning}", file=sys.stderr)
    rows = f"{report['ticks']} ticks" if report["ticks"] is not None else "no signal log"
    print(f"wrote {report['out']} ({args.format}: {rows}, {len(report['topics'])} topics, "
          f"{sum(report['topics'].values())} messages)")
    return 0


def cmd_bag_recover(args) -> int:
    from quad_recording.bag_recover import format_recover_report, recover
    from quad_recording.bag_tools import BagError

    try:
        report = recover(args.path, args.output)
    except BagError as err:
        return _fail(err)
    print(format_recover_report(report))
    return 0


def _default_plot_dir(paths: list[str]) -> Path:
    from quad_recording.bag_tools import resolve_bag

    if len(paths) > 1:
        return Path("plots-overlay")
    from quad_recording.run_files import in_process_run

    path = Path(paths[0])
    if path.suffix == ".npz":
        return path.with_name(f"{path.stem}_plots")
    if in_process_run(path) is not None:
        return path / "plots"
    ref = resolve_bag(path)
    if ref.run_dir is not None and ref.bag_dir is not None and ref.bag_dir.parent == ref.run_dir:
        return ref.run_dir / "plots"
    where = ref.bag_dir if ref.bag_dir is not None else ref.mcap_files[0]
    return where.with_name(f"{where.name.removesuffix('.mcap')}_plots")


def cmd_plot(args) -> int:
    from quad_recording.bag_tools import BagError

    try:
        from quad_studies.plots import plot_overlay, plot_run

        out = Path(args.output) if args.output else _default_plot_dir(args.paths)
        if len(args.paths) == 1 and not args.labels:
            written = plot_run(args.paths[0], out)
        else:
            written = plot_overlay(args.paths, out, args.labels)
    except BagError as err:
        return _fail(err)
    print(f"wrote {len(written)} figures to {out}: {', '.join(p.name for p in written)}")
    return 0


def cmd_replay(args) -> int:
    """``quad replay``: play a bag (exit 0 done, 2 bad input, 3 interrupted or not all acknowledged), or
    with ``--check`` a controller regression (quad_bringup.replay_check: 0 match, 1 mismatch)."""
    if args.check is not None:
        from quad_bringup.replay_check import cmd_check

        playback = {"--rate": args.rate != 1.0, "--loop": args.loop, "--topics": args.topics,
                    "--exclude-topics": args.exclude_topics, "--remap": args.remap,
                    "--start-offset": args.start_offset, "--start-paused": args.start_paused,
                    "--clock": args.clock is not None, "--wait-for-subscribers": args.wait_for_subscribers,
                    "--domain-id": args.domain_id is not None, "--live": args.live}
        given = [name for name, value in playback.items() if value]
        if given:
            return _fail(ValueError(f"{', '.join(given)}: playback options do not apply with --check (it feeds the "
                                    f"node every recorded input, tick by tick, in a domain of its own)"))
        return cmd_check(args)
    from quad_recording.bag_tools import BagError
    from quad_recording.replay import Player, PlayOptions, format_report, load_recording

    if args.set:
        return _fail(ValueError("--set only applies with --check (a replay sends recorded messages unchanged)"))
    from quad_bringup.live import serving, settings_from_args

    options = PlayOptions(rate=args.rate, loop=args.loop, topics=args.topics, exclude_topics=args.exclude_topics,
                          remap=args.remap, start_offset_s=args.start_offset, start_paused=args.start_paused,
                          clock_hz=args.clock, wait_for_subscribers=args.wait_for_subscribers,
                          keyboard=not args.disable_keyboard_controls)
    from quad_bringup.dds import (
        DomainUnavailable,
        applied_environment,
        graph_environment,
        held_by_run,
        lease_domain_id,
    )

    try:
        live = settings_from_args(args, hold=False)  # --live: the port is checked before anything starts
        player = Player(load_recording(args.path), options, log=lambda text: print(text, file=sys.stderr, flush=True))
        # The domain's lease, for the whole replay: a live run holds its domain's, so a replay into it is
        # refused (it would mix recorded commands into the run's graph), and no run starts into the replay's.
        # A domain another tool holds (a test that leased it for the nodes it replays to) is played into.
        domain = args.domain_id if args.domain_id is not None else _environment_domain()
        with contextlib.ExitStack() as stack:
            try:
                stack.enter_context(lease_domain_id(domain, purpose="quad replay"))
            except DomainUnavailable:
                if held_by_run(domain):
                    raise
            if args.domain_id is not None:
                stack.enter_context(applied_environment(graph_environment(args.domain_id)))
            stack.enter_context(serving(live))
            report = player.run()
    except (BagError, ValueError, DomainUnavailable) as err:
        return _fail(err)
    print(format_report(report))
    return 0 if not report.interrupted and report.acknowledged else 3


def _environment_domain() -> int:
    """The DDS domain rcl will use: ROS_DOMAIN_ID, or 0."""
    import os

    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    try:
        return int(text) if text else 0
    except ValueError:
        raise ValueError(f"ROS_DOMAIN_ID={text!r} is not a domain number") from None


def add_commands(subparsers) -> None:
    """Register ``bag`` (info, export, recover), ``plot`` and ``replay`` on ``quad``'s subparsers."""
    from quad_bringup.live import add_live_options

    bag = subparsers.add_parser("bag", help="inspect, export and recover recorded bags",
                                description="Inspect, export and recover recorded runs (rosbag2 layout, MCAP).")
    verbs = bag.add_subparsers(dest="bag_command", required=True, metavar="{info,export,recover}")

    info = verbs.add_parser("info", help="what `ros2 bag info` prints, plus the run's status and metrics")
    info.add_argument("path", metavar="RUN_OR_BAG", help="run directory, bag directory or .mcap file")
    info.add_argument("--json", action="store_true", help="print the information as JSON")
    info.set_defaults(handler=cmd_bag_info)

    export = verbs.add_parser("export", help="the signal log and raw topics as CSV files or one NPZ archive")
    export.add_argument("path", metavar="RUN_OR_BAG", help="run directory, bag directory or .mcap file")
    export.add_argument("-f", "--format", required=True, choices=("csv", "npz"),
                        help="csv: a directory (signals.csv over ticks, topics/*.csv); npz: one archive")
    export.add_argument("-o", "--output", metavar="OUT", default=None,
                        help="output directory (csv) or file (npz); default: <run>/export[.npz]")
    export.set_defaults(handler=cmd_bag_export)

    rec = verbs.add_parser("recover", help="a complete bag from an MCAP file whose writer died (no footer)")
    rec.add_argument("path", metavar="BAG", help="bag directory (with or without metadata.yaml) or .mcap file")
    rec.add_argument("-o", "--output", metavar="PATH", default=None,
                     help="the new bag directory (default: <bag>_recovered beside the input)")
    rec.set_defaults(handler=cmd_bag_recover)

    plot = subparsers.add_parser("plot", help="the paper's Figs. 3-7 (and the observer) of runs, as PNG",
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    plot.add_argument("paths", nargs="+", metavar="RUN_OR_BAG",
                      help="one run (its figures) or several (overlaid); .npz exports work too")
    plot.add_argument("-o", "--output", metavar="DIR", default=None,
                      help="where the PNG files go (default: <run>/plots, or ./plots-overlay for several runs)")
    plot.add_argument("--labels", nargs="+", metavar="LABEL", default=None,
                      help="legend names of the runs, one per RUN_OR_BAG (default: run ids)")
    plot.set_defaults(handler=cmd_plot)

    replay = subparsers.add_parser(
        "replay", help="republish a recorded run with its timing and QoS, or --check a controller against it",
        description="Republish a bag's messages (raw CDR) with their recorded timing and QoS, like `ros2 bag "
                    "play`; with --check NODE, run that controller node on the recorded inputs and compare "
                    "its outputs with the recorded ones. Give RUN_OR_BAG first: --clock and --topics take "
                    "optional or several values.")
    replay.add_argument("path", metavar="RUN_OR_BAG", help="run directory, bag directory or .mcap file")
    replay.add_argument("-r", "--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    replay.add_argument("-l", "--loop", action="store_true", help="play again from the start when done (Ctrl-C "
                        "stops)")
    replay.add_argument("--topics", nargs="+", metavar="TOPIC", default=None, help="play only these topics")
    replay.add_argument("--exclude-topics", nargs="+", metavar="TOPIC", default=None, help="play all but these")
    replay.add_argument("-m", "--remap", action="append", default=[], metavar="FROM:=TO",
                        help="publish topic FROM under the name TO; repeatable")
    replay.add_argument("--start-offset", type=float, default=0.0, metavar="SECONDS",
                        help="start this many seconds (of recorded time) after the first message")
    replay.add_argument("-p", "--start-paused", action="store_true",
                        help="start paused; resume with the space key or the ~/resume (or ~/toggle_paused) "
                             "service of node quad_replay")
    replay.add_argument("--clock", type=float, nargs="?", const=40.0, default=None, metavar="HZ",
                        help="publish /clock at HZ (default 40) from the replay's time, instead of the bag's /clock")
    replay.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="before the first message, wait (up to 30 s) until every topic has N subscribers")
    replay.add_argument("--disable-keyboard-controls", action="store_true", help="no space-to-pause on a terminal")
    add_live_options(replay)
    replay.add_argument("--domain-id", type=int, default=None, metavar="ID",
                        help="DDS domain ID with the loopback-only profile (default: the environment's "
                             "ROS_DOMAIN_ID and DDS settings)")
    check = replay.add_argument_group("controller regression (--check)")
    check.add_argument("--check", metavar="NODE", default=None,
                       help="altitude, position, observer, attitude or reference (or the node's full name)")
    check.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                       help="override one of the checked node's parameters (as `quad run --set`); repeatable")
    check.add_argument("--tolerance", type=float, default=1e-9,
                       help="largest absolute difference per field that still counts as a match (default 1e-9)")
    check.add_argument("--timeout", type=float, default=20.0, metavar="SECONDS",
                       help="give up when the node sends nothing new for this long (default 20)")
    replay.set_defaults(handler=cmd_replay)


def main(argv=None) -> int:
    """Stand-alone entry point (``python -m quad_cli.bag_cli bag info RUN``) until cli.py has it."""
    parser = argparse.ArgumentParser(prog="quad")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
