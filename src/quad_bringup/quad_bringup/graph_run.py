"""``quad run``: the whole graph, one OS process per node, in a DDS domain of its own, recorded.

Order of events:
1. every node's parameters are loaded and validated (nothing starts if one is wrong);
2. ``runs/<id>/params.yaml`` is written: the effective parameters of every node, which each node
   process then reads with ``--ros-args --params-file`` as any ROS node would;
3. a free ROS_DOMAIN_ID is leased and discovery is kept on loopback (quad_bringup.dds);
4. the recorder starts and says it is subscribed; then the six graph nodes start;
5. the plant starts ticking once every node is connected, and ends the run (completed, a limit, an
   input timeout); a node that dies or a Ctrl-C ends it too;
6. the nodes are stopped (plant and controllers first, the recorder last so it drains), and
   ``metrics.json`` is computed from the bag and the nodes' exit summaries.

A process that dies (docs/faults.md): a graph node that exits once the plant is ticking is recorded
(name, exit code or signal, wall time) and the plant is left to run its failsafe, which ends the run
with ``node_lost`` (bounded: the supervisor stops waiting after the failsafe's deadline and phases plus
``graph.input_timeout_s``); before the plant ticks it ends the run at once (``node_exited:<name>``).
The plant dying ends the run with ``plant_lost``; the recorder dying with ``recorder_lost`` (its bag is
left for ``quad bag recover``). ``metrics.json`` lists these under ``deaths``, with the simulation time
the graph had reached.

``--compose`` replaces steps 4 and 6's processes by one: quad_bringup.container runs the recorder and
the six nodes under one executor (same topics, same handshake), stops them itself when the run ends,
and is stopped like the recorder (SIGINT, then its drain) on Ctrl-C.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

from quad_bringup.bag import topic_counts
from quad_bringup.bag_signals import IncompleteBag, signal_log
from quad_bringup.cli import make_run_dir
from quad_bringup.dds import allocate_domain_id, graph_environment
from quad_bringup.graph_config import NODES, active_controllers, load_run_config
from quad_bringup.launcher import ProcessGroup
from quad_bringup.live import LiveRun
from quad_bringup.metrics import TrackingBounds, compute_metrics, metrics_table, tracked_status, tracking_verdict
from quad_bringup.recorder_node import read_summary, wait_until_ready
from quad_bringup.run_files import read_json, write_json
from quad_common.params import dump_parameter_file
from quad_common.shared_params import model_from_params, timing_from_params
from quad_common.validation import Bounds

MODULES = {
    "plant": "quad_plant.plant_node",
    "reference": "quad_reference.reference_node",
    "altitude_controller": "quad_altitude_ctrl.altitude_node",
    "position_controller": "quad_position_ctrl.position_node",
    "disturbance_observer": "quad_observer.observer_node",
    "attitude_controller": "quad_attitude_ctrl.attitude_node",
    "scene": "quad_viz.scene_node",
}
GRAPH_NODES = [spec.name for spec in NODES] + ["recorder"]
CONTAINER = "container"  # the process name of a composed run (``quad run --compose``)


def write_node_parameters(config, run_dir: Path, mode: str) -> Path:
    """The run's params.yaml: every node's validated values, plus use_sim_time and the run's graph."""
    nodes_dir = run_dir / "nodes"
    for name, values in config.values.items():
        config.values[name] = dict(values, **{"graph.nodes": list(GRAPH_NODES), "graph.summary_dir": str(nodes_dir),
                                              "graph.mode": mode})
    path = run_dir / "params.yaml"
    path.write_text(dump_parameter_file({"/**": {"use_sim_time": True}, **config.values}))
    return path


def run_graph(args) -> int:
    config = load_run_config(args.scenario, args.set, scheme=args.scheme, member=getattr(args, "member", None))
    mode = "realtime" if getattr(args, "realtime", False) else "lockstep"
    compose = getattr(args, "compose", False)
    live = LiveRun.from_args(args)  # --live: the port is checked before anything starts
    run_dir = make_run_dir(Path(args.runs_dir), args.run_id, args.scenario)
    params_file = write_node_parameters(config, run_dir, mode)
    plant_values = config.node("plant")
    timing = timing_from_params(plant_values)
    duration = plant_values["duration_s"]
    python = sys.executable
    status, detail = "unknown", ""
    wall_start = time.monotonic()
    tick_start = None
    with allocate_domain_id() as lease, ProcessGroup(run_dir / "logs") as group:
        env = graph_environment(int(lease), network=getattr(args, "network", False))
        # How tools (quad param --run) join this run's graph while it is going.
        run_info = {"domain_id": int(lease), "network": getattr(args, "network", False), "finished": False}
        write_json(run_dir / "run.json", run_info)
        if compose:
            # Every node and the recorder in one process (quad_bringup.container), same topics.
            before, after = live.container_args() if live else ([], [])
            first = group.start(CONTAINER, [python, "-m", "quad_bringup.container", *before, "--ros-args",
                                            "--params-file", str(params_file), "-p",
                                            f"recorder:output_dir:={run_dir / 'bag'}", *after], env=env)
            if live:
                live.attach(group.log_path(CONTAINER), lambda: first.poll() is None)
        else:
            if live:
                live.start(run_dir / "logs", env)
            first = group.start("recorder", [python, "-m", "quad_bringup.recorder_node", "--ros-args",
                                             "-p", f"output_dir:={run_dir / 'bag'}"], env=env)
        try:
            wait_until_ready(run_dir / "bag", timeout=30.0, pid=first.pid,
                             alive=lambda: first.poll() is None)
        except (TimeoutError, RuntimeError) as err:
            print(f"quad: {'container' if compose else 'recorder'} did not start: {err}\n"
                  f"{group.describe_failures()}", file=sys.stderr)
            return 5
        if live and not live.wait(run_dir):
            group.stop()
            live.finish(run_dir)
            return 2
        if not compose:
            for spec in NODES:
                group.start(spec.name, [python, "-m", MODULES[spec.name], "--ros-args", "--params-file",
                                        str(params_file)], env=env)
        run_info["processes"] = {name: group.pid(name) for name in group.names}  # for tools (quad faults)
        write_json(run_dir / "run.json", run_info)
        deaths: list[dict] = []
        try:
            status, detail, tick_start = _supervise(group, run_dir, duration, args.quiet, deaths,
                                                    _failsafe_budget_s(plant_values),
                                                    on_started=live.release if live else None)
        except KeyboardInterrupt:
            status, detail = "interrupted", "Ctrl-C"
            print("\nquad: interrupted; stopping the graph cleanly", file=sys.stderr)
        if compose:
            group.stop(names=[CONTAINER], grace_s=10.0)  # it stops its nodes, then the recorder drains
        else:
            # Plant and controllers first; the recorder last, so it drains what is still in flight.
            group.stop(names=[s.name for s in NODES])
            group.stop(names=["recorder"], grace_s=10.0)
        if live:
            live.finish(run_dir)
        exit_codes = {name: group.returncode(name) for name in group.names}
        write_json(run_dir / "run.json", {**run_info, "finished": True})
    wall_total = time.monotonic() - wall_start
    return _report(run_dir, config, timing, status, detail, exit_codes, wall_total, tick_start, args, compose,
                   deaths)


def _failsafe_budget_s(plant_values) -> float:
    """Wall time the supervisor gives the plant, after a node died, to end the run itself: the failsafe's
    deadline, its two phases (simulation time, run at about real time) and the input deadline as slack."""
    return (plant_values["failsafe.deadline_s"] + plant_values["failsafe.hold_s"] + plant_values["failsafe.hover_s"]
            + plant_values["graph.input_timeout_s"])


def describe_exit(code: int) -> str:
    """'killed by SIGKILL' for a negative return code, 'exited with N' otherwise."""
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with {code}"


def _supervise(group: ProcessGroup, run_dir: Path, duration: float, quiet: bool, deaths: list[dict],
               failsafe_budget_s: float = 0.0, on_started=None):
    """Wait for the plant to end the run; watch for processes that die (recorded into ``deaths``).
    ``on_started()`` is called once the plant ticks. Returns (status, detail, t_start)."""
    nodes_dir = run_dir / "nodes"
    last_print = 0.0
    tick_start = None
    composed = CONTAINER in group.names
    plant_log = group.log_path(CONTAINER if composed else "plant")
    wall0 = time.monotonic()
    plant_ticking = False
    give_up_at = None  # set when a node died while the plant ticks: the plant's failsafe must end the run
    while True:
        exited = dict(group.poll())
        now = time.monotonic()
        for name, code in exited.items():
            # A death: killed by a signal, or gone without its exit summary (a crash, the recorder).
            died = code < 0 or name == "recorder" or not (nodes_dir / f"{name}.json").exists()
            if died and name not in {d["process"] for d in deaths}:
                deaths.append({"process": name, "returncode": code, "how": describe_exit(code),
                               "wall_s": round(now - wall0, 3)})
        if composed and CONTAINER in exited:
            return (*_container_outcome(group, nodes_dir, exited[CONTAINER]), tick_start)
        if "plant" in exited:
            summary = read_json(nodes_dir / "plant.json") or {}
            code = exited["plant"]
            if summary:
                return summary.get("status", f"plant_exit_{code}"), summary.get("detail", ""), tick_start
            status = "plant_lost" if code < 0 else f"plant_exit_{code}"
            return status, f"plant {describe_exit(code)}", tick_start
        if "recorder" in exited:
            how = f"recorder {describe_exit(exited['recorder'])}"
            recorder = read_json(run_dir / "recorder.json") or {}
            if recorder.get("error"):  # it failed and said why (a write error: a full disk)
                reason = recorder["error"].strip().splitlines()[-1]
                return "recorder_failed", f"{how}: {reason}; the bag's completed chunks survive", tick_start
            return ("recorder_lost", f"{how}; the bag's completed chunks survive: quad bag recover "
                    f"{run_dir / 'bag'}", tick_start)
        if not plant_ticking:
            plant_ticking = bool(_log_lines(plant_log, "started:"))
            if plant_ticking and on_started is not None:
                on_started()
        others = {n: c for n, c in exited.items() if n != "plant"}
        if others:
            name, code = next(iter(others.items()))
            if plant_ticking and give_up_at is None:
                give_up_at = now + failsafe_budget_s  # the plant notices and runs its failsafe
            if not plant_ticking or now >= give_up_at:
                summary = read_json(nodes_dir / f"{name}.json") or {}
                detail = summary.get("detail") or group.tail(name, 5)
                return f"node_exited:{name}", f"{name} {describe_exit(code)}: {detail}", tick_start
        if not quiet and now - last_print > 0.5:
            last_print = now
            line = _progress_line(plant_log)
            if line:
                if tick_start is None:
                    tick_start = now
                print(f"\r  {line}", end="", file=sys.stderr, flush=True)
        time.sleep(0.05)


def _container_outcome(group: ProcessGroup, nodes_dir: Path, code: int) -> tuple[str, str]:
    """(status, detail) of a composed run, from the summaries its nodes wrote before it exited."""
    summaries = {spec.name: read_json(nodes_dir / f"{spec.name}.json") or {} for spec in NODES}
    plant = summaries["plant"]
    if plant.get("status", "stopped") != "stopped":
        return plant["status"], plant.get("detail", "")
    for name, summary in summaries.items():  # a node that ended the run, as a node process exiting would
        if summary.get("status", "stopped") != "stopped":
            return f"node_exited:{name}", f"{name} ended with {summary['status']}: {summary.get('detail', '')}"
    return f"container_exit_{code}", group.tail(CONTAINER, 5)


def _death_sim_time(process: str, summaries: dict, timing) -> float | None:
    """Simulation time the graph had reached when ``process`` died: for a node, the tick the plant's
    failsafe started at (the first tick the graph could not complete), else the plant's end; for the
    plant, the last tick any surviving node completed."""
    plant = summaries.get("plant") or {}
    if process != "plant":
        if plant.get("failsafe"):
            return plant["failsafe"]["time_s"]
        return plant.get("end_time_s")
    ticks = [s.get("last_tick", -1) for n, s in summaries.items() if s and n != "plant"]
    return timing.tick_time(max(ticks)) if ticks and max(ticks) >= 0 else None


def _log_lines(log: Path, word: str, tail_bytes: int = 2000) -> list[str]:
    """The lines holding ``word`` among the last ``tail_bytes`` of a log."""
    try:
        with log.open("rb") as f:
            f.seek(0, 2)
            size = f.tell()
            f.seek(max(0, size - tail_bytes))
            return [ln for ln in f.read().decode(errors="replace").splitlines() if word in ln]
    except OSError:
        return []


def _progress_line(plant_log: Path) -> str:
    """The plant's last progress line (it logs 'progress t=... rtf=...')."""
    lines = _log_lines(plant_log, "progress")
    return lines[-1].split("progress", 1)[1].strip() if lines else ""


def _report(run_dir, config, timing, status, detail, exit_codes, wall_total, tick_start, args,
            compose=False, deaths=()) -> int:
    nodes_dir = run_dir / "nodes"
    summaries = {p.stem: read_json(p) for p in sorted(nodes_dir.glob("*.json"))}
    recorder = None
    try:
        recorder = read_summary(run_dir / "bag")
    except (OSError, ValueError):
        pass
    bag_dir = run_dir / "bag"
    result = {"mode": "graph", "composed": compose, "scenario": args.scenario, "scheme": args.scheme,
              "controllers": active_controllers(config), "exit_status": status,
              "detail": detail, "wall_time_s": wall_total, "exit_codes": exit_codes}
    try:
        counts = topic_counts(bag_dir)
    except Exception as err:  # a bag that cannot be read is reported, not raised
        counts, result["bag_error"] = {}, str(err)
    published: dict[str, int] = {}
    for summary in summaries.values():
        for topic, n in (summary or {}).get("published", {}).items():
            published[topic] = published.get(topic, 0) + n
    result["messages"] = {topic: {"published": published.get(topic, 0), "recorded": counts.get(topic, 0)}
                          for topic in sorted(set(published) | set(counts))}
    result["messages_lost"] = sum(max(0, v["published"] - v["recorded"]) for v in result["messages"].values())
    if "bag_error" in result:  # nothing could be counted: not "everything lost"
        result["messages_lost"] = None
        result["messages_lost_note"] = f"the bag has no index; count after: quad bag recover {bag_dir}"
    # A process that died wrote no summary: what it published is unknown, so its topics are not in the count.
    result["unaccounted_publishers"] = sorted(n for n in exit_codes if n in MODULES and not summaries.get(n))
    result["rejected_inputs"] = {name: s["rejected"] for name, s in summaries.items() if s and s.get("rejected")}
    # Commands the allocation had to replace (non-finite) or raise (negative thrust): never sent as they were.
    result["infeasible_commands"] = (summaries.get("attitude_controller") or {}).get("infeasible_commands", 0)
    plant = summaries.get("plant") or {}
    result["failsafe"] = plant.get("failsafe")
    result["deaths"] = [dict(d, sim_time_s=_death_sim_time(d["process"], summaries, timing)) for d in deaths]
    end_time = plant.get("end_time_s", 0.0)
    result["end_time_s"] = end_time
    result["ticks"] = plant.get("ticks", 0)
    result["run_wall_time_s"] = plant.get("run_wall_time_s")
    if plant.get("run_wall_time_s"):
        result["real_time_factor"] = end_time / plant["run_wall_time_s"]
    result["recorder"] = recorder
    metrics = None
    if counts:
        try:
            realtime = config.node("plant")["graph.mode"] == "realtime"
            undecodable: dict[str, int] = {}
            log = signal_log(bag_dir, timing, model_from_params(config.node("plant")).arm_length,
                             ticks=plant.get("ticks") or None, hold_missing=realtime,
                             bounds=Bounds.from_params(config.node("plant")), undecodable=undecodable)
            if undecodable:  # recorded from a foreign or broken publisher; left out of the signals
                result["undecodable_messages"] = undecodable
            if log["t"].size:
                plant_values = config.node("plant")
                bounds = TrackingBounds.from_params(plant_values)
                metrics = compute_metrics(log, bounds.settle_s, rotor_speed_max=plant_values["model.rotor_speed_max"])
                result.update(metrics)
                # The tracking verdict: a run that completed but lost the reference (exit code 3).
                result["tracking_verdict"] = tracking_verdict(log, bounds)
                status, lost = tracked_status(status, result["tracking_verdict"])
                if lost:
                    detail = lost
                    result["exit_status"], result["detail"] = status, detail
        except IncompleteBag as err:
            result["metrics_error"] = str(err)
        except Exception as err:  # metrics are a by-product: metrics.json must still be written
            result["metrics_error"] = f"{type(err).__name__}: {err}"
    write_json(run_dir / "metrics.json", result)
    if not args.quiet:
        print(file=sys.stderr)
    if metrics is not None:
        print(metrics_table(metrics))
    rtf = result.get("real_time_factor")
    print(f"status {status} at t = {end_time:.3f} s" + (f" ({detail})" if detail else "") +
          (f"; real-time factor {rtf:.2f}" if rtf else "") + f"; wall {wall_total:.1f} s including start-up")
    for death in result["deaths"]:
        t = death["sim_time_s"]
        print(f"process {death['process']} {death['how']} {death['wall_s']:.1f} s after start"
              + (f", at simulation time {t:.3f} s" if t is not None else ""))
    print(f"messages lost: {result['messages_lost'] if result['messages_lost'] is not None else 'unknown'}"
          + (f" (not counted: {', '.join(result['unaccounted_publishers'])} died without a summary)"
             if result["unaccounted_publishers"] else "") + f"; wrote {run_dir}")
    return 0 if status == "completed" and result["messages_lost"] == 0 else 3
