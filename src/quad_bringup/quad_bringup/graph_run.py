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

Process layouts (``graph.layout``, ``--layout``, quad_bringup.layouts) group nodes into processes: a group
of several nodes is a quad_bringup.container (same topics, same handshake). ``--compose`` (layout
``composed``) runs the recorder and every node in one; it stops them itself when the run ends, and is
stopped like the recorder (SIGINT, then its drain) on Ctrl-C. In every layout a process that dies takes
all its nodes: ``deaths`` names them, and the failsafe runs as for one node.
"""

from __future__ import annotations

import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

from quad_bringup.dds import (
    RUN_PROFILE_NAME,
    RUN_PURPOSE,
    SHM_NEEDED_BYTES,
    TOOL_PROFILE_NAME,
    allocate_domain_id,
    graph_environment,
    host_profile_xml,
    new_partition,
    run_profile_xml,
    shm_free_bytes,
)
from quad_bringup.graph_config import NODES
from quad_bringup.hosts import check_hosts, explain_startup, netns_prefix
from quad_bringup.launcher import ProcessGroup
from quad_bringup.layouts import CONTAINER, RECORDER, Layout, load_layout
from quad_bringup.live import LiveRun
from quad_bringup.run_report import MODULES, report_run
from quad_bringup.run_request import RunOutcome, RunRequest
from quad_bringup.run_status import EXIT_BAD_INPUT, EXIT_NOT_STARTED
from quad_bringup.scheduling import (
    HANG_GRACE_S,
    HangWatch,
    check_priority,
    enter_real_time,
    supervising_in_real_time,
)
from quad_common.errors import LaunchError
from quad_common.params import dump_parameter_file
from quad_common.shared_params import timing_from_params
from quad_recording.recorder_node import wait_until_ready
from quad_recording.run_files import make_run_dir, read_json, release_reserve, write_json

GRAPH_NODES = [spec.name for spec in NODES] + [RECORDER]
#: Exit codes a graph node or the container ends with on its own (quad_common.node_runner: ok,
#: parameter error, a fault); anything else (a signal, an uncaught exception) is a death.
NORMAL_EXIT_CODES = (0, 2, 4)
#: Signals quad run turns into a clean stop and a summary (status ``interrupted``).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(Exception):
    """A stop signal arrived (SIGINT, SIGTERM, SIGHUP): stop the graph, then report."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _StopSignals:
    """While installed, the first stop signal raises Interrupted in the main thread, a second one
    (during the stop) raises it again so the stop hurries, later ones are ignored."""

    def __init__(self):
        self.received: list[int] = []
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():  # signals reach the main thread only
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum, frame):
        self.received.append(signum)
        if len(self.received) <= 2:
            raise Interrupted(signum)

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def write_node_parameters(config, run_dir: Path, mode: str) -> Path:
    """The run's params.yaml: every node's validated values, plus use_sim_time and the run's graph."""
    nodes_dir = run_dir / "nodes"
    for name, values in config.values.items():
        config.values[name] = dict(values, **{"graph.nodes": list(GRAPH_NODES), "graph.summary_dir": str(nodes_dir),
                                              "graph.mode": mode})
    path = run_dir / "params.yaml"
    path.write_text(dump_parameter_file({"/**": {"use_sim_time": True}, **config.values}))
    return path


def run_graph(request: RunRequest) -> RunOutcome:
    """``quad run`` (graph mode): the exit code of run_status.judge, 2 (raised as LaunchError or
    ParameterError: nothing started) or 5 (the recorder did not start)."""
    config = request.load_config(extra_overrides=launch_overrides(request))
    layout = load_layout(config.node("plant")["graph.layout"])
    live = LiveRun.from_args(request, layout.composed)  # --live: the port is checked before anything starts
    network = request.network
    if layout.hosts is not None:  # namespaces, addresses, ip and root: checked before anything starts
        if live or network:
            raise LaunchError(f"a layout with hosts ({layout.name}) makes its own DDS profiles; --live and --network "
                              "do not go with it")
        check_hosts(layout.hosts)
    priority = config.node("plant")["graph.priority"]
    if priority:
        check_priority(priority)
    with _StopSignals():
        try:
            # The lease first: without a domain nothing is created (a failed start leaves no run directory).
            with allocate_domain_id(purpose=f"{RUN_PURPOSE} in {Path(request.runs_dir).absolute()}") as lease:
                run_dir = make_run_dir(Path(request.runs_dir), request.run_id, request.scenario)
                try:
                    files = _write_start_files(config, run_dir, int(lease), network,
                                               "realtime" if request.realtime else "lockstep", layout)
                except OSError as err:
                    shutil.rmtree(run_dir, ignore_errors=True)
                    raise LaunchError(f"cannot write the run's files into {run_dir}: {err.strerror}") from None
                files["priority"] = priority
                return RunOutcome(run_dir, _fly(request, config, layout, run_dir, int(lease), network, files, live))
        except Interrupted as sig:  # before anything started
            print(f"quad: interrupted ({sig}) before the graph started", file=sys.stderr)
            return RunOutcome(None, 130)


def launch_overrides(request: RunRequest) -> list[str]:
    """``--layout NAME|FILE``, ``--compose`` (layout ``composed``) and ``--priority N`` as the ``/**.graph.*``
    overrides they are; ``--compose`` and another layout at once are refused."""
    chosen = request.layout
    if request.compose:
        if chosen not in (None, "composed"):
            from quad_common.params import ParameterError

            raise ParameterError("--compose", f"is layout 'composed'; --layout {chosen} asks for another",
                                 source="the command line")
        chosen = "composed"
    priority = request.priority
    return ([] if chosen is None else [f"/**.graph.layout={chosen}"]) + (
        [] if priority is None else [f"/**.graph.priority={priority}"])


def process_argv(layout: Layout, process: str, params_file: Path, bag_dir: Path, before=(), after=()) -> list[str]:
    """The command line of one process of ``layout``: a node's own entry point, the recorder's, or a
    container of the group's nodes (``before``/``after``: the live bridge's container options)."""
    nodes = layout.groups[process]
    if nodes == (RECORDER,):
        return [sys.executable, "-m", "quad_recording.recorder_node", "--ros-args", "-p", f"output_dir:={bag_dir}"]
    if len(nodes) == 1 and not before and not after:
        return [sys.executable, "-m", MODULES[nodes[0]], "--ros-args", "--params-file", str(params_file)]
    recorder = ["-p", f"recorder:output_dir:={bag_dir}"] if RECORDER in nodes else []
    return [sys.executable, "-m", "quad_bringup.container", "--nodes", ",".join(nodes), *before, "--ros-args",
            "--params-file", str(params_file), *recorder, *after]


def _write_start_files(config, run_dir: Path, domain_id: int, network: bool, mode: str, layout: Layout) -> dict:
    """params.yaml and the run's DDS profile (its own partition; UDP only when /dev/shm is short); with hosts,
    one profile per host (``fastdds-<host>.xml``, quad_bringup.hosts), the plant's host's as the run's."""
    params_file = write_node_parameters(config, run_dir, mode)
    partition = new_partition(domain_id)
    if layout.hosts is not None:
        profiles = {}
        for host in layout.hosts.by_name.values():
            profiles[host.name] = run_dir / f"fastdds-{host.name}.xml"
            profiles[host.name].write_text(host_profile_xml(host.address, layout.hosts.addresses, partition))
        profile = run_dir / RUN_PROFILE_NAME
        shutil.copyfile(profiles[layout.hosts.of_group(layout.process_of("plant")).name], profile)
        return {"params": params_file, "profile": profile, "tool_profile": profile, "partition": partition,
                "shared_memory": False, "mode": mode, "host_profiles": profiles}
    free = shm_free_bytes()
    shared_memory = free is None or free >= SHM_NEEDED_BYTES
    if not shared_memory:
        print(f"quad: warning: only {free >> 20} MiB free in /dev/shm (a run needs {SHM_NEEDED_BYTES >> 20} MiB for "
              "Fast DDS's shared memory); this run uses UDP on loopback only", file=sys.stderr)
    profile = run_dir / RUN_PROFILE_NAME
    profile.write_text(run_profile_xml(network, partition, shared_memory))
    tool_profile = run_dir / TOOL_PROFILE_NAME
    tool_profile.write_text(run_profile_xml(network, partition, shared_memory=False))
    return {"params": params_file, "profile": profile, "tool_profile": tool_profile, "partition": partition,
            "shared_memory": shared_memory, "mode": mode}


def _fly(request: RunRequest, config, layout: Layout, run_dir: Path, domain_id: int, network: bool, files: dict,
         live: LiveRun | None) -> int:
    plant_values = config.node("plant")
    timing = timing_from_params(plant_values)
    params_file = files["params"]
    bag_dir = run_dir / "bag"
    first_name = layout.process_of(RECORDER)
    status, detail = "unknown", ""
    wall_start = time.monotonic()
    tick_start = None
    deaths: list[dict] = []
    # ProcessGroup leaves SIGTERM to us (it only takes it over while it is at its default).
    with ProcessGroup(run_dir / "logs") as group, supervising_in_real_time(files["priority"]):
        env = graph_environment(domain_id, network=network, profile=files["profile"])
        # How tools (quad param --run, quad faults) join this run's graph while it is going.
        run_info = {"domain_id": domain_id, "network": network, "partition": files["partition"],
                    "profile": RUN_PROFILE_NAME, "tool_profile": files["tool_profile"].name,
                    "shared_memory": files["shared_memory"], "launcher_pid": os.getpid(),
                    "finished": False}
        write_json(run_dir / "run.json", run_info)
        try:
            first = _start_recorder_process(group, layout, run_dir, domain_id, files, env, live)
            try:
                wait_until_ready(bag_dir, timeout=30.0, pid=first.pid, alive=lambda: first.poll() is None)
            except (TimeoutError, RuntimeError) as err:
                group.stop()
                if live:
                    live.finish(run_dir)
                print(f"quad: {first_name} did not start: {err}\n{group.describe_failures()}", file=sys.stderr)
                write_json(run_dir / "run.json", {**run_info, "finished": True})
                return EXIT_NOT_STARTED
            if live and not live.wait(run_dir):
                group.stop()
                live.finish(run_dir)
                write_json(run_dir / "run.json", {**run_info, "finished": True})
                return EXIT_BAD_INPUT
            for process in layout.groups:
                if process != first_name:
                    _start(group, layout, process, params_file, bag_dir, domain_id, files, env)
            run_info["processes"] = {name: group.pid(name) for name in group.names}  # for tools (quad faults)
            run_info["layout"] = layout.describe()
            write_json(run_dir / "run.json", run_info)
            hang = HangWatch(group.pid(layout.process_of("plant")),
                             plant_values["graph.startup_timeout_s"] + HANG_GRACE_S,
                             (budget_s := _failsafe_budget_s(plant_values)) + HANG_GRACE_S)
            def on_started() -> None:  # the plant ticks: start-up is over
                if files["priority"]:
                    enter_real_time([pid for pid in map(group.pid, group.names) if pid], files["priority"])
                if live:
                    live.release()

            status, detail, tick_start = _supervise(group, run_dir, layout, request.quiet, deaths, budget_s,
                                                    on_started=on_started, hang=hang)
        except (KeyboardInterrupt, Interrupted) as sig:
            name = str(sig) if isinstance(sig, Interrupted) else "SIGINT"
            status, detail = "interrupted", f"{name} to quad run"
            print(f"\nquad: interrupted ({name}); stopping the graph cleanly", file=sys.stderr)
        # The end-of-run files must fit even on a full disk: give the reserve back before the nodes write
        # their summaries (and the recorder its recorder.json).
        release_reserve(run_dir)
        _stop_graph(group, layout)
        if live:
            live.finish(run_dir)
        exit_codes = {name: group.returncode(name) for name in group.names}
    if not run_dir.exists():  # deleted while the graph ran: put the summary where the user looks for it
        run_dir.mkdir(parents=True, exist_ok=True)
    status, detail = _final_status(status, detail, run_dir, exit_codes, layout, plant_values)
    wall_total = time.monotonic() - wall_start
    try:
        code = report_run(run_dir, config, timing, status, detail, exit_codes, wall_total, tick_start, request,
                          layout, deaths)
    finally:
        try:
            write_json(run_dir / "run.json", {**run_info, "finished": True})
        except OSError as err:
            print(f"quad: error: cannot write {run_dir / 'run.json'}: {err.strerror}", file=sys.stderr)
    return code


def _start(group: ProcessGroup, layout: Layout, process: str, params_file: Path, bag_dir: Path, domain_id: int,
           files: dict, env: dict):
    """Start one process of the layout: on this host with the run's environment, or inside its host's network
    namespace with that host's DDS profile."""
    argv = process_argv(layout, process, params_file, bag_dir)
    if layout.hosts is not None:
        host = layout.hosts.of_group(process)
        env = graph_environment(domain_id, profile=files["host_profiles"][host.name])
        argv = [*netns_prefix(host), *argv]
    return group.start(process, argv, env=env)


def _start_recorder_process(group: ProcessGroup, layout: Layout, run_dir: Path, domain_id: int, files: dict,
                            env: dict, live: LiveRun | None):
    """Start the process holding the recorder (first: the graph's publishers wait for its subscriptions),
    with the live bridge beside it or, composed, inside it."""
    first_name, params_file, bag_dir = layout.process_of(RECORDER), files["params"], run_dir / "bag"
    if layout.composed:
        # Every node and the recorder in one process (quad_bringup.container), same topics; the live
        # bridge is one more of its components.
        before, after = live.container_args() if live else ([], [])
        first = group.start(first_name, process_argv(layout, first_name, params_file, bag_dir, before, after),
                            env=env)
        if live:
            live.attach(group.log_path(first_name), lambda: first.poll() is None)
        return first
    if live:
        live.start(run_dir / "logs", env)
    return _start(group, layout, first_name, params_file, bag_dir, domain_id, files, env)


def _stop_graph(group: ProcessGroup, layout: Layout) -> None:
    """Plant and controllers first; the recorder's process last (10 s grace), so it drains what is still in
    flight (a container with the recorder stops its nodes, then the recorder drains). A second stop signal
    meanwhile hurries it."""
    try:
        group.stop(names=layout.graph_processes())
        group.stop(names=[layout.process_of(RECORDER)], grace_s=10.0)
    except (KeyboardInterrupt, Interrupted):
        print("quad: stopping faster", file=sys.stderr)
        try:
            group.stop(grace_s=0.0, term_s=0.5)
        except (KeyboardInterrupt, Interrupted):
            pass


def _final_status(status: str, detail: str, run_dir: Path, exit_codes: dict, layout: Layout,
                  plant_values) -> tuple[str, str]:
    """The supervisor's status, corrected by what the plant wrote once everything stopped: a limit the
    plant reached while the supervisor waited for a dead node's failsafe is the run's end, not the death
    (the death stays in ``deaths``); with hosts, a start that timed out names the host that did not answer
    and the nodes that were to run there."""
    plant = read_json(run_dir / "nodes" / "plant.json") or {}
    if status == "startup_timeout" or (status.startswith("node_exited:") and not plant.get("ticks")):
        summaries = {p.stem: read_json(p) for p in sorted((run_dir / "nodes").glob("*.json"))}
        unanswered = explain_startup(layout, summaries, plant_values["graph.startup_timeout_s"])
        if unanswered:
            return "startup_timeout", unanswered
    if status.startswith("node_exited:"):
        if plant.get("status") not in (None, "stopped", "completed"):
            return plant["status"], f"{plant.get('detail', '')} (after {detail})"
    return status, detail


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


def is_death(name: str, code: int) -> bool:
    """Whether a process that exited on its own (before quad run stopped it) died: a signal, or an exit
    code no node ends with by itself (an uncaught exception). The recorder ends only when told to, so
    its own exits are statuses (recorder_failed, recorder_stopped), a death only when killed."""
    if code < 0:
        return True
    return name != "recorder" and code not in NORMAL_EXIT_CODES


def _run_dir_identity(run_dir: Path):
    try:
        st = run_dir.stat()
        return st.st_dev, st.st_ino
    except OSError:
        return None


def _supervise(group: ProcessGroup, run_dir: Path, layout: Layout, quiet: bool, deaths: list[dict],
               failsafe_budget_s: float = 0.0, on_started=None, hang: HangWatch | None = None):
    """Wait for the plant to end the run; watch for processes that die (recorded into ``deaths``, with the
    nodes each took) and for the run directory to disappear. A node ended when its own process exited or,
    in a container of several, when it wrote its exit summary (the container writes it as the node ends).
    ``on_started()`` is called once the plant ticks. Returns (status, detail, t_start)."""
    nodes_dir = run_dir / "nodes"
    last_print = 0.0
    tick_start = None
    plant_process, recorder_process = layout.process_of("plant"), layout.process_of(RECORDER)
    plant_log = group.log_path(plant_process)
    wall0 = time.monotonic()
    plant_ticking = False
    give_up_at = None  # set when a node died while the plant ticks: the plant's failsafe must end the run
    identity = _run_dir_identity(run_dir)
    while True:
        exited = dict(group.poll())
        now = time.monotonic()
        _note_deaths(layout, exited, deaths, round(now - wall0, 3))
        if _run_dir_identity(run_dir) != identity:
            return ("run_dir_lost", f"{run_dir} was deleted or replaced {now - wall0:.1f} s after the start; the bag "
                    "and the nodes' files in it are gone", tick_start)
        if layout.composed and CONTAINER in exited:
            return (*_container_outcome(group, nodes_dir, exited[CONTAINER]), tick_start)
        ended = _plant_outcome(layout, exited, run_dir)
        if ended is not None:
            return (*ended, tick_start)
        if recorder_process in exited:
            return (*_recorder_outcome(layout, exited[recorder_process], run_dir), tick_start)
        if not plant_ticking:
            plant_ticking = bool(_log_lines(plant_log, "started:"))
            if plant_ticking and on_started is not None:
                on_started()
        hung = hang.check(now, plant_ticking) if hang is not None else None
        if hung:
            return "graph_hung", hung, tick_start
        ended = _ended_elsewhere(layout, exited, nodes_dir, plant_process)
        if ended:
            name, how, detail = ended
            if plant_ticking and give_up_at is None:
                give_up_at = now + failsafe_budget_s  # the plant notices and runs its failsafe
            if not plant_ticking or now >= give_up_at:
                return f"node_exited:{name}", f"{name} {how}: {detail or group.tail(name, 5)}", tick_start
        if not quiet and now - last_print > 0.5:
            last_print = now
            line = _progress_line(plant_log)
            if line:
                if tick_start is None:
                    tick_start = now
                print(f"\r  {line}", end="", file=sys.stderr, flush=True)
        time.sleep(0.05)


def _note_deaths(layout: Layout, exited: dict, deaths: list[dict], wall_s: float) -> None:
    """Record each process that died (is_death) once, with the nodes it took."""
    for name, code in exited.items():
        if is_death(name, code) and name not in {d["process"] for d in deaths}:
            deaths.append({"process": name, "nodes": list(layout.groups[name]), "returncode": code,
                           "how": describe_exit(code), "wall_s": wall_s})


def _plant_outcome(layout: Layout, exited: dict, run_dir: Path) -> tuple[str, str] | None:
    """(status, detail) once the plant's process exited or, in a process of several, the plant ended by itself
    (its summary says so); else None."""
    nodes_dir = run_dir / "nodes"
    plant_process, recorder_process = layout.process_of("plant"), layout.process_of(RECORDER)
    plant_summary = read_json(nodes_dir / "plant.json") if len(layout.groups[plant_process]) > 1 else None
    if not (plant_process in exited or (plant_summary and plant_summary.get("status") not in (None, "stopped"))):
        return None
    summary = read_json(nodes_dir / "plant.json") or {}
    code = exited.get(plant_process)
    how = f"plant {describe_exit(code)}" if code is not None else "plant"
    if plant_process != "plant":
        how += f" (process {plant_process}: {', '.join(layout.groups[plant_process])})"
    if summary.get("status") == "stopped":  # a signal quad run did not send
        return "plant_stopped", summary.get("detail") or how
    if summary:
        return summary.get("status", f"plant_exit_{code}"), summary.get("detail", "")
    status = "plant_lost" if code < 0 else f"plant_exit_{code}"
    if plant_process == recorder_process:  # the recorder went with it
        how += f"; the bag's completed chunks survive: quad bag recover {run_dir / 'bag'}"
    return status, how


def _recorder_outcome(layout: Layout, code: int, run_dir: Path) -> tuple[str, str]:
    """(status, detail) of a run whose recorder's process exited with ``code``: failed (and said why), stopped
    from outside with its bag closed, or lost."""
    recorder_process = layout.process_of(RECORDER)
    how = f"recorder {describe_exit(code)}"
    if recorder_process != RECORDER:
        how += f" (process {recorder_process}: {', '.join(layout.groups[recorder_process])})"
    recorder = read_json(run_dir / "recorder.json") or {}
    if recorder.get("error"):  # it failed and said why (a write error: a full disk)
        reason = recorder["error"].strip().splitlines()[-1]
        return "recorder_failed", f"{how}: {reason}; the bag's completed chunks survive"
    if code >= 0 and recorder.get("clean"):  # stopped by a signal from outside, bag closed
        return ("recorder_stopped", f"{how} after {recorder.get('stop_reason') or 'a signal'}; the bag is "
                "closed but ends there")
    return ("recorder_lost", f"{how}; the bag's completed chunks survive: quad bag recover "
            f"{run_dir / 'bag'}")


def _ended_elsewhere(layout: Layout, exited: dict, nodes_dir: Path, plant_process: str):
    """(name, how, detail) of the first process other than the plant's that exited (name: the node, or the
    container, whose nodes the detail lists), or of a node of a still running container that ended by itself
    (its summary says so), else None."""
    for process, code in exited.items():
        if process == plant_process:
            continue
        nodes = layout.groups[process]
        summary = read_json(nodes_dir / f"{nodes[0]}.json") or {} if len(nodes) == 1 else {}
        detail = summary.get("detail", "")
        if len(nodes) > 1:
            detail = f"its nodes {', '.join(nodes)} with it"
        return process, describe_exit(code), detail
    for process, nodes in layout.groups.items():
        if len(nodes) == 1 or process in exited:
            continue
        for node in nodes:
            if node == RECORDER:
                continue
            summary = read_json(nodes_dir / f"{node}.json") or {}
            if summary.get("status", "stopped") != "stopped":
                return node, f"ended with {summary['status']} (in process {process})", summary.get("detail", "")
    return None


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
