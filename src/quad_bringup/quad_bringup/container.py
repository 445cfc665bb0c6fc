"""A component container for the graph: some (or all) nodes of a run in ONE process, under ONE EventsExecutor.

    python -m quad_bringup.container [--nodes plant,recorder] [--live] --ros-args --params-file params.yaml \
        -p recorder:output_dir:=BAG

What ``rclcpp_components``' container does for C++ nodes, for ours. The nodes named by ``--nodes`` (default:
every node of the graph and the recorder, ``quad run --compose``; a process layout's group otherwise,
quad_bringup.layouts) are constructed in this process, in one rclpy context (hence one DDS participant),
and spun by one single-threaded :func:`rclpy.experimental.EventsExecutor`. They still talk over the same
DDS topics with the same QoS as in every other layout, so the lockstep handshake, the deadlines, the bag
and the results are the same; only the transport between the nodes of this process becomes Fast DDS's
intra-process delivery.

Parameters come from the global ROS arguments, as for a node process: ``params.yaml`` (the run's
file, one section per node plus ``/**``) and node-prefixed overrides such as
``-p recorder:output_dir:=...``. The recorder, as when it runs on its own, never uses sim time.

Run and shutdown:

* a node that ends (the plant completed or hit a limit, a node timed out) writes its exit summary at once,
  as a node process would exit: quad run reads it there (quad_bringup.graph_run);
* the container spins until SIGINT/SIGTERM arrives, or, without the recorder, until every node of it has
  ended, or, holding every node of the graph (``composed``), until one has ended (nothing else can stop
  it then);
* the graph nodes are then taken off the executor (they only finish the events already queued; what
  they publish lands in the recorder's reader queues at once), the recorder (if here) drains as it does
  on a signal (``drain_quiet_s``, ``drain_max_s``; a second signal skips the drain), every node waits (2 s
  in all) until its messages are acknowledged and writes its exit summary again (final counts), and the
  recorder closes its bag and writes ``recorder.json``;
* the exit code is the first non-zero exit code of a node (2: parameters, 4: a fault), 1 if a callback
  raised or the bag was not closed cleanly, else 0.
"""

from __future__ import annotations

import importlib
import signal
import sys
import time
import traceback
from dataclasses import dataclass, field

import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from quad_bringup.graph_config import NODES
from quad_bringup.layouts import RECORDER
from quad_common.node_runner import EXIT_OK, EXIT_PARAMETERS, StopSignals
from quad_common.param_services import ParameterServer
from quad_common.params import ParameterError
from quad_recording.recorder_node import SPIN_SLICE_S, Recorder, RecorderError, SpinUntilStopped, _drain

# The graph's nodes as "module:class", in the order the bring-up starts their processes (graph_config.NODES).
COMPONENTS = {spec.name: spec.component for spec in NODES}
EXIT_CALLBACK_ERROR = 1
#: How long the nodes of a container wait, in all, for their last messages to be acknowledged on stopping.
DELIVERY_WAIT_S = 2.0


def component_class(name: str):
    module, _, cls = COMPONENTS[name].partition(":")
    return getattr(importlib.import_module(module), cls)


def parse_options(argv: list[str]) -> tuple[list[str], bool]:
    """(node names, live) from the options before ``--ros-args``: ``--nodes a,b`` (default: every node and
    the recorder) and ``--live``."""
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    names = [*COMPONENTS, RECORDER]
    if "--nodes" in own:
        at = own.index("--nodes")
        if at + 1 >= len(own):
            raise SystemExit("container: --nodes needs a comma-separated list of nodes")
        names = [n for n in own[at + 1].split(",") if n]
        unknown = [n for n in names if n not in COMPONENTS and n != RECORDER]
        if unknown or not names:
            raise SystemExit(f"container: unknown node(s) {unknown} (known: {', '.join([*COMPONENTS, RECORDER])})")
    return names, "--live" in own


class _EndOfSpin:
    """The spin of a container without the recorder: ends on a signal or once every node has ended (the
    recorder's container uses recorder_node.SpinUntilStopped, which also flushes the bag)."""

    def __init__(self, stop: StopSignals, ends=()):
        self.future = Future()
        self.stop = stop
        self.pending = 0
        self.wait_for(ends)

    def wait_for(self, ends) -> None:
        """Also end once every one of ``ends`` (futures) is done."""
        self.pending += len(ends)
        for end in ends:
            end.add_done_callback(self._one_ended)

    def on_signal(self, signum, frame) -> None:
        """The handler of SIGINT/SIGTERM: the spin ends at once, even while the executor is busy (its timeout
        only applies when idle; a completed future ends it)."""
        self.stop(signum, frame)
        if not self.future.done():
            self.future.set_result("signal")

    def _one_ended(self, _future) -> None:
        self.pending -= 1
        if self.pending <= 0 and not self.future.done():
            self.future.set_result("ended")

    def spin(self, executor) -> None:
        while not self.stop.count and not self.future.done() and rclpy.ok():
            executor.spin_until_future_complete(self.future, timeout_sec=SPIN_SLICE_S)


class _StartFailed(Exception):
    """A part of the container could not be created: the message to print and the exit code."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.code = code


@dataclass
class _Parts:
    """What the container created, for the stop (each None or empty until created)."""

    recorder: Recorder | None = None
    nodes: list = field(default_factory=list)
    server: ParameterServer | None = None
    bridge: object | None = None
    executor: object | None = None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    names, live = parse_options(argv)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    end_of_spin = None if RECORDER in names else _EndOfSpin(stop, ())
    handler = stop if end_of_spin is None else end_of_spin.on_signal
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    parts = _Parts()
    code = EXIT_OK
    error = None
    try:
        try:
            _create(parts, names, live)
        except _StartFailed as failed:
            print(str(failed), file=sys.stderr, flush=True)
            return failed.code
        error = _spin(parts, names, stop, end_of_spin)
        error = _wind_down(parts, stop, error)
        for node in parts.nodes:
            if node.exit_code != EXIT_OK:
                node.get_logger().error(f"{node.status}: {node.status_detail}")
                code = code or node.exit_code
            node.write_summary()
    finally:
        code = _tear_down(parts, stop, error, code)
    return code


def _create(parts: _Parts, names: list[str], live: bool) -> None:
    """The recorder (if named), the graph nodes named, their parameter services and (``live``) the bridge, into
    ``parts``. Raises _StartFailed."""
    try:
        if RECORDER in names:
            parts.recorder = Recorder(parameter_overrides=[Parameter("use_sim_time", value=False)])
    except RecorderError as err:
        raise _StartFailed(f"container: recorder: {err}", 2) from None
    for name in COMPONENTS:
        if name not in names:
            continue
        cls = component_class(name)
        try:
            parts.nodes.append(cls())
        except ParameterError as err:
            raise _StartFailed(f"container: {cls.__name__}: parameter error: {err}", EXIT_PARAMETERS) from None
    parts.server = ParameterServer()  # every node's parameter services, on a thread of their own
    for node in parts.nodes:
        parts.server.serve(node)
        # A node that ends says so at once, as its own process would by exiting (quad run reads it).
        node.done.add_done_callback(lambda _f, node=node: node.write_summary())
    if live:
        from quad_viz.bridge import LiveBridge

        plant = next((n for n in parts.nodes if n.get_name() == "plant"), None)
        if plant is None:
            raise _StartFailed("container: --live needs the plant in this container", EXIT_PARAMETERS)
        try:  # never on sim time: its clock's /clock subscription would count in the handshake
            parts.bridge = LiveBridge(graph_started=lambda: plant.started,
                                      parameter_overrides=[Parameter("use_sim_time", value=False)])
        except ParameterError as err:
            raise _StartFailed(f"container: live bridge: {err}", EXIT_PARAMETERS) from None


def _spin(parts: _Parts, names: list[str], stop, end_of_spin) -> str | None:
    """Spin every part under one EventsExecutor until the run ends; the traceback of a callback that raised."""
    from rclpy.experimental import EventsExecutor

    recorder, nodes = parts.recorder, parts.nodes
    parts.executor = executor = EventsExecutor()
    hosts = ([recorder] if recorder is not None else []) + nodes + ([parts.bridge] if parts.bridge is not None else [])
    for node in hosts:
        executor.add_node(node)
    if recorder is not None:
        recorder.write_ready_file()
    (recorder or nodes[0]).get_logger().info(f"composed {len(names)} nodes: {', '.join(names)}")
    composed = set(names) == {*COMPONENTS, RECORDER}
    try:
        if recorder is not None:  # the recorder ends when told, or (composed) when the run does
            SpinUntilStopped(recorder, stop, [node.done for node in nodes] if composed else ()).spin(executor)
        else:
            end_of_spin.wait_for([node.done for node in nodes])
            end_of_spin.spin(executor)
    except Exception:
        error = traceback.format_exc()
        (recorder or nodes[0]).get_logger().error(f"a callback raised; stopping the run:\n{error}")
        return error
    return None


def _wind_down(parts: _Parts, stop, error: str | None) -> str | None:
    """Stop the graph, as the bring-up stops the node processes before the recorder's, and let the recorder
    drain; returns ``error`` with any traceback of the drain added."""
    executor, recorder = parts.executor, parts.recorder
    # Removal takes effect when the executor next runs: events queued before it still reach the nodes, so
    # their summaries (what they published) are written only after the drain.
    for node in parts.nodes:
        executor.remove_node(node)
    if recorder is not None:
        try:
            _drain(recorder, executor, stop)
        except Exception:
            error = (error + "\n" if error else "") + traceback.format_exc()
            recorder.get_logger().error(error)
    if parts.bridge is not None:
        executor.remove_node(parts.bridge)
        parts.bridge.write_summary()
    _wait_for_delivery(parts.nodes)
    return error


def _tear_down(parts: _Parts, stop, error: str | None, code: int) -> int:
    """Close what was created (the recorder's bag with ``error``); the exit code, EXIT_CALLBACK_ERROR if the
    bag did not close cleanly and nothing else failed first."""
    if parts.server is not None:
        parts.server.stop()
    recorder = parts.recorder
    if recorder is not None:
        recorder.stop_reason = stop.reason
        summary = recorder.finish(error)
        recorder.get_logger().info(f"wrote {summary['total']} messages: {summary['counts']}")
        if not summary["clean"]:
            code = code or EXIT_CALLBACK_ERROR
    if parts.executor is not None:
        parts.executor.shutdown()
    for node in parts.nodes + ([parts.bridge] if parts.bridge is not None else []):
        node.destroy_node()
    if recorder is not None:
        recorder.destroy_node()
    rclpy.try_shutdown()
    return code


def _wait_for_delivery(nodes, budget_s: float = DELIVERY_WAIT_S) -> None:
    """Each node's last messages acknowledged by their subscribers in other processes (DDS acknowledges
    without the executor), within ``budget_s`` in all: a dead subscriber must not hold the stop."""
    deadline = time.monotonic() + budget_s
    for node in nodes:
        if not rclpy.ok():
            return
        try:
            node.wait_for_delivery(max(deadline - time.monotonic(), 0.001))
        except Exception as err:  # never fatal: the summary still gets written
            node.get_logger().warning(f"could not wait for delivery: {err}")


if __name__ == "__main__":
    sys.exit(main())
