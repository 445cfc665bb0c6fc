"""What every node of the graph shares: :class:`QuadNode`, a node with parameters from a schema, topics
from the table, the start-up handshake and watchdog (quad_common.node_watchdog), checked inputs and tick
gates (quad_common.input_checks, quad_common.tick_gate), law switching (quad_common.law_switching) and an
exit summary; and :class:`OuterLoopNode`, the outer-loop controllers' node. A process runs one with
quad_common.node_runner.run_node.

A node subclass only converts messages and calls its law (docs/architecture.md, "Nodes").
"""

from __future__ import annotations

import json
import time
from collections import Counter
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future

from quad_common import messages
from quad_common.frames import odometry_from_values, reference_from_values
from quad_common.input_checks import InputChecks
from quad_common.law_switching import LawSwitching
from quad_common.message_types import messages_type
from quad_common.node_params import declare_schema
from quad_common.node_runner import EXIT_OK
from quad_common.node_watchdog import WATCH_PERIOD_S, StartupWatchdog
from quad_common.params import ParamSchema
from quad_common.shared_params import SHARED_SCHEMA, timing_from_params
from quad_common.tick_gate import any_unavailable
from quad_common.topics import DIAGNOSTICS, Topic, to_rclpy_qos
from quad_common.validation import Bounds


class QuadNode(InputChecks, StartupWatchdog, LawSwitching, Node):
    """Base of every graph node: parameters, topics, the handshake and watchdog (quad_common.node_watchdog),
    checked inputs (quad_common.input_checks), law switching (quad_common.law_switching), the exit summary."""

    def __init__(self, name: str, schema: ParamSchema, registry=None, mutable_extra: tuple[str, ...] = ()):
        # Parameter services run off the tick's executor (quad_common.param_services, started by run_node
        # and the container once the node is built), so answering them never delays a tick.
        super().__init__(name, start_parameter_services=False)
        self.registry = registry
        self.mutable_extra = mutable_extra
        self.params = declare_schema(self, SHARED_SCHEMA + schema, self.is_mutable)
        self.timing = timing_from_params(self.params)
        self.graph_nodes = tuple(self.params["graph.nodes"])
        self.lockstep = self.params["graph.mode"] == "lockstep"
        self.published: Counter = Counter()
        self.received: Counter = Counter()
        self.rejected: Counter = Counter()  # topic -> implausible messages
        self.dropped: Counter = Counter()  # topic -> messages stamped beyond a gate's horizon
        self.law_failures = 0  # ticks whose law output was not finite (or raised)
        self._law_streak = 0
        self.lost_inputs: list[dict] = []  # inputs declared lost (reported as input_lost)
        self.stalls = {"count": 0, "total_s": 0.0, "max_s": 0.0}
        self._subscribed: dict[str, object] = {}  # topic name -> subscription (for the writer check)
        self._writers = None  # quad_common.writers.WriterWatch, once ready
        self._watch_runs = 0
        self.bounds = Bounds.from_params(self.params)
        self.last_good: dict[str, object] = {}  # gate input name -> its last plausible message
        self.input_topics: dict[str, Topic] = {}  # gate input name -> topic (for waiting reports)
        self.optional_subscriptions: list[str] = []  # topics this node subscribes to as an optional subscriber
        self.optional_subscribers: dict[str, set[str]] = {}  # topic -> nodes that announced subscribing
        self._stall_reported_tick = -2
        self.done = Future()
        self.status: str | None = None
        self.status_detail = ""
        self.exit_code = EXIT_OK
        self.last_tick = -1
        self._publishers_by_topic: dict[str, tuple[Topic, object]] = {}
        self._topic_names: dict[object, str] = {}  # publisher -> topic name (pub.topic_name asks rcl each time)
        self._ready_sent = False
        self._diagnostics = self.publisher(DIAGNOSTICS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._steady = steady
        self._watchdog = self.create_timer(WATCH_PERIOD_S, self._watch, clock=steady)
        self._created_ns = self._last_progress_ns = self._last_watch_ns = steady.now().nanoseconds
        # Since when the node has been waiting for its tick's inputs, NOT moved on by its own stalls (as
        # _last_progress_ns is, for the input deadline): the stall report says how long the inputs have
        # really been missing. A node starved for about the report time otherwise reported only after
        # the plant's deadline, and the plant named it instead of the dead node upstream
        # (kill_reference at load 7, the attitude node starved 0.98 s).
        self._awaited_since_ns = self._last_progress_ns
        self.running = False  # set once the first tick's inputs arrived

    def publisher(self, topic: Topic):
        pub = self.create_publisher(messages_type(topic), topic.name, to_rclpy_qos(topic.qos))
        self._publishers_by_topic[topic.name] = (topic, pub)
        self._topic_names[pub] = topic.name
        return pub

    def publish(self, pub, msg) -> None:
        pub.publish(msg)
        self.published[self._topic_names.get(pub) or pub.topic_name] += 1

    def report(self, level: str, message: str, **values) -> None:
        ns = messages.stamp_ns(self.get_clock().now().to_msg())
        self.publish(self._diagnostics, messages.diagnostics_msg(ns, self.get_name(), level, message, values))

    def progress(self, tick: int) -> None:
        """Call when a tick completed: feeds the deadline."""
        self.last_tick = tick
        self.running = True
        # time.monotonic_ns() reads the clock of self._steady (CLOCK_MONOTONIC) without building an
        # rclpy Time: this runs every tick.
        self._last_progress_ns = self._awaited_since_ns = time.monotonic_ns()

    def stop_by_signal(self, signum: int) -> None:
        """A stop signal arrived (from a signal handler: nothing is published here). The summary says
        which one and when; the spin ends."""
        import signal

        if self.status is None:
            self.status = "stopped"
            self.status_detail = f"{signal.Signals(signum).name} received after tick {self.last_tick}"
        if not self.done.done():
            self.done.set_result("stopped")

    def finish(self, status: str, detail: str = "", exit_code: int = EXIT_OK) -> None:
        """End this node's run with a named status (idempotent)."""
        if self.status is not None:
            return
        self.status, self.status_detail, self.exit_code = status, detail, exit_code
        level = "ok" if exit_code == EXIT_OK else "error"
        if rclpy.ok():
            self.report(level, status, detail=detail, last_tick=self.last_tick, **self.final_report_values())
        if not self.done.done():
            self.done.set_result(status)

    def final_report_values(self) -> dict:
        """Hook: more values of the final status report on /diagnostics (the plant's deadline misses)."""
        return {}

    def summary(self) -> dict:
        return {"node": self.get_name(), "status": self.status or "stopped", "detail": self.status_detail,
                "last_tick": self.last_tick, "published": dict(self.published), "received": dict(self.received),
                "rejected": dict(self.rejected), "dropped": dict(self.dropped), "law_failures": self.law_failures,
                "lost_inputs": self.lost_inputs, "foreign_publishers": self._writers.found if self._writers else [],
                "stalls": self.stalls if self.stalls["count"] else None}

    def write_summary(self) -> bool:
        """Write ``<graph.summary_dir>/<node>.json``; False (logged) when it cannot be written (a full or
        vanished run directory): the node still exits normally."""
        directory = self.params["graph.summary_dir"]
        if not directory:
            return True
        path = Path(directory) / f"{self.get_name()}.json"
        tmp = path.with_suffix(".json.tmp")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp.write_text(json.dumps(self.summary(), indent=2) + "\n")
            tmp.replace(path)
        except OSError as err:
            self.get_logger().error(f"cannot write the exit summary {path}: {err.strerror}")
            return False
        return True


class OuterLoopNode(QuadNode):
    """An outer-loop controller (altitude, position): at each outer tick, the state and the reference
    stamped with that tick go through the active law of the node's registry; ``law_inputs`` and
    ``output_msg`` adapt messages to the loop's law interface. ``safe_output`` is what it publishes for
    a tick whose input was rejected before any plausible one arrived (zero virtual acceleration).

    From the second outer tick on, the tick also waits for the attitude node's unallocated acceleration
    stamped the tick before (the mean over the outer period the last output was held): the law's
    ``anti_windup`` gets this loop's part of it (``unallocated``) before it updates. It cannot deadlock:
    the attitude node publishes it on a tick that needs nothing of this one."""

    safe_output = None
    _OUTER_INPUTS = ("odom", "reference")

    def __init__(self, name: str, registry, output: Topic):
        from quad_common.topics import ODOM_OUTER, REFERENCE, UNALLOCATED_ACCEL

        self._schema = registry.schema
        super().__init__(name, self._schema, registry)
        self.outer_dt = self.timing.dt * self.timing.outer_every
        self.enable_switching(self.outer_dt)
        self.last_output = None
        self.pub = self.publisher(output)
        self.gate = self.tick_gate(lambda k: self._OUTER_INPUTS + (("unallocated",) if k > 0 else ()), self._on_tick,
                                   trigger="odom", step=self.timing.outer_every)
        self.gate_input("odom", ODOM_OUTER)
        self.gate_input("reference", REFERENCE)
        self.gate_input("unallocated", UNALLOCATED_ACCEL, tick_offset=1)

    def registry_schema(self) -> ParamSchema:
        return self._schema

    def _on_tick(self, k: int, inputs: dict) -> None:
        from quad_common.frames import odometry_to_state

        if self.status is not None or "reference" not in inputs:
            return
        output = None
        if not any_unavailable(inputs):  # else an input was rejected before any good one came
            state = odometry_to_state(odometry_from_values(inputs["odom"].values))
            law_inputs = self.law_inputs(state, self.reference_point(inputs["reference"], k))
            if "unallocated" in inputs:  # about the law that produced the held output: before any switch
                self.switcher.active.anti_windup(self.unallocated(inputs["unallocated"].values))
            self.apply_switch(k, self.last_output, law_inputs)
            output = self.law_output(k, lambda: self.switcher.active.update(law_inputs, self.outer_dt),
                                     self.switcher.active_name)
        if output is None:  # hold the last output, or the safe one
            output = self.last_output if self.last_output is not None else self.safe_output
        self.last_output = output
        self.publish(self.pub, self.output_msg(k, output))
        self.progress(k)

    def reference_point(self, msg, k: int):
        """The point of a reference message that applies at tick k."""
        j = k - self.tick_of(msg)
        return reference_from_values(msg.values[min(max(j, 0), len(msg.values) - 1)])

    def law_inputs(self, state, reference):
        """The loop's typed inputs (quad_common.law_api) from the state and the reference point."""
        raise NotImplementedError

    def unallocated(self, accel) -> object:
        """This loop's part of the unallocated (Vx, Vy, Vz), as its law's ``anti_windup`` takes it."""
        raise NotImplementedError

    def output_msg(self, k: int, output):
        raise NotImplementedError
