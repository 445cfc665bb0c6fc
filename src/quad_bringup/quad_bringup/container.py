"""A component container for the graph: every node of a run in ONE process, under ONE EventsExecutor.

    python -m quad_bringup.container --ros-args --params-file params.yaml -p recorder:output_dir:=BAG

What ``rclcpp_components``' container does for C++ nodes, for ours: the six graph nodes (plant,
reference, altitude_controller, position_controller, disturbance_observer, attitude_controller) and the
recorder are constructed in this process, in one rclpy context (hence one DDS participant), and spun
by one single-threaded :func:`rclpy.experimental.EventsExecutor`. They still talk over the same DDS
topics with the same QoS as the one-process-per-node graph (``quad run``), so the lockstep handshake,
the deadlines, the bag and the results are the same; only the transport between them becomes
in-process delivery.

Parameters come from the global ROS arguments, as for a node process: ``params.yaml`` (the run's
file, one section per node plus ``/**``) and node-prefixed overrides such as
``-p recorder:output_dir:=...``. The recorder, as when it runs on its own, never uses sim time.

Run and shutdown:

* the container spins until the plant finishes (completed, a limit, a timeout), another node ends
  the run (a startup or input timeout), or SIGINT/SIGTERM arrives;
* the graph nodes are then taken off the executor (they only finish the events already queued; what
  they publish lands in the recorder's reader queues at once), the recorder drains as it does on a
  signal (``drain_quiet_s``, ``drain_max_s``; a second signal skips the drain), every node writes its
  exit summary (:meth:`QuadNode.write_summary`), and the recorder closes its bag and writes
  ``recorder.json``;
* the exit code is the first non-zero exit code of a node (2: parameters, 4: a fault), 1 if a callback
  raised or the bag was not closed cleanly, else 0.
"""

from __future__ import annotations

import importlib
import signal
import sys
import traceback

import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from quad_bringup.recorder_node import Recorder, RecorderError, SpinUntilStopped, _drain, _StopRequest
from quad_common.node_support import EXIT_OK, EXIT_PARAMETERS
from quad_common.param_services import ParameterServer
from quad_common.params import ParameterError

# The graph's nodes as "module:class", in the order the bring-up starts their processes.
COMPONENTS = {
    "plant": "quad_plant.plant_node:PlantNode",
    "reference": "quad_reference.reference_node:ReferenceNode",
    "altitude_controller": "quad_altitude_ctrl.altitude_node:AltitudeNode",
    "position_controller": "quad_position_ctrl.position_node:PositionNode",
    "disturbance_observer": "quad_observer.observer_node:ObserverNode",
    "attitude_controller": "quad_attitude_ctrl.attitude_node:AttitudeNode",
    "scene": "quad_viz.scene_node:SceneNode",
}
EXIT_CALLBACK_ERROR = 1


def component_class(name: str):
    module, _, cls = COMPONENTS[name].partition(":")
    return getattr(importlib.import_module(module), cls)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    # --live (before --ros-args): the live bridge as one more component (quad_viz.bridge, quad_bringup.live).
    live = "--live" in argv[:argv.index("--ros-args")] if "--ros-args" in argv else "--live" in argv
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = _StopRequest()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    from rclpy.experimental import EventsExecutor

    recorder = bridge = server = None
    nodes: list = []
    code = EXIT_OK
    error = None
    executor = None
    try:
        try:
            recorder = Recorder(parameter_overrides=[Parameter("use_sim_time", value=False)])
        except RecorderError as err:
            print(f"container: recorder: {err}", file=sys.stderr, flush=True)
            return 2
        for name in COMPONENTS:
            cls = component_class(name)
            try:
                nodes.append(cls())
            except ParameterError as err:
                print(f"container: {cls.__name__}: parameter error: {err}", file=sys.stderr, flush=True)
                return EXIT_PARAMETERS
        server = ParameterServer()  # every node's parameter services, on a thread of their own
        for node in nodes:
            server.serve(node)
        if live:
            from quad_viz.bridge import LiveBridge

            plant = nodes[0]
            try:  # never on sim time: its clock's /clock subscription would count in the handshake
                bridge = LiveBridge(graph_started=lambda: plant.started,
                                    parameter_overrides=[Parameter("use_sim_time", value=False)])
            except ParameterError as err:
                print(f"container: live bridge: {err}", file=sys.stderr, flush=True)
                return EXIT_PARAMETERS
        executor = EventsExecutor()
        executor.add_node(recorder)
        for node in nodes + ([bridge] if bridge is not None else []):
            executor.add_node(node)
        recorder.write_ready_file()
        recorder.get_logger().info(f"composed {len(nodes) + 1} nodes: recorder, {', '.join(COMPONENTS)}")
        try:
            SpinUntilStopped(recorder, stop, [node.done for node in nodes]).spin(executor)
        except Exception:
            error = traceback.format_exc()
            recorder.get_logger().error(f"a callback raised; stopping the run:\n{error}")
        # Stop the graph, as the bring-up stops the node processes before the recorder's. Removal takes
        # effect when the executor next runs: events queued before it still reach the nodes, so their
        # summaries (what they published) are written only after the drain.
        for node in nodes:
            executor.remove_node(node)
        try:
            _drain(recorder, executor, stop)
        except Exception:
            error = (error + "\n" if error else "") + traceback.format_exc()
            recorder.get_logger().error(error)
        if bridge is not None:
            executor.remove_node(bridge)
            bridge.write_summary()
        for node in nodes:
            if node.exit_code != EXIT_OK:
                node.get_logger().error(f"{node.status}: {node.status_detail}")
                code = code or node.exit_code
            node.write_summary()
    finally:
        if server is not None:
            server.stop()
        if recorder is not None:
            recorder.stop_reason = stop.reason
            summary = recorder.finish(error)
            recorder.get_logger().info(f"wrote {summary['total']} messages: {summary['counts']}")
            if not summary["clean"]:
                code = code or EXIT_CALLBACK_ERROR
        if executor is not None:
            executor.shutdown()
        for node in nodes + ([bridge] if bridge is not None else []):
            node.destroy_node()
        if recorder is not None:
            recorder.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
