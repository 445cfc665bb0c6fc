"""What every node of the graph shares: parameters from a schema, topics from the table, start-up
handshake, lockstep gates, deadlines, diagnostics and an exit summary.

A node subclass only converts messages and calls its law (docs/architecture.md, "Nodes").

Start-up: a node is *connected* when each of its publishers has matched every subscriber the topic
table expects among ``graph.nodes``. Reliable writers resend to matched readers, so from then on nothing
it publishes is lost. It then announces ``ready`` on /diagnostics (which the plant subscribes to, so the announcement is
itself delivered reliably); the plant starts ticking once every node of the run is ready and its own
publishers are connected.

Deadlines run on the wall clock (a steady-time timer), so a node notices a dead peer even though
simulation time has stopped. A lockstep node stalled for ``STALL_REPORT_FRACTION`` of
``graph.input_timeout_s`` says so once on /diagnostics (``waiting``, with the topics it lacks): the plant
follows these reports to name the node that stopped (docs/faults.md).

Bad input: every subscription to a topic of quad_common.validation's table checks each message
(NaN, infinity, absurd magnitude, broken structure). A rejected message is counted, reported on
/diagnostics (level warn, ``rejected_input``) and replaced, for the tick it was stamped with, by the
input's last good message, or by ``UNAVAILABLE`` when there is none yet (the node then publishes its
safe output). It never reaches a law.
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from pathlib import Path
from typing import NamedTuple

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from quad_common import cdr, messages
from quad_common.frames import odometry_from_values, reference_from_values
from quad_common.law_plugins import first_non_finite
from quad_common.params import ParameterError, ParamSchema
from quad_common.shared_params import SHARED_SCHEMA, STALL_REPORT_FRACTION, timing_from_params
from quad_common.topics import DIAGNOSTICS, Topic, to_rclpy_qos
from quad_common.validation import TOPIC_FIELDS, Bounds, MessageCheck, Rejection

EXIT_OK = 0
EXIT_PARAMETERS = 2
EXIT_FAULT = 4

#: Rejections reported on /diagnostics per topic: the first ones, then every REPORT_EVERY-th (all are counted).
REPORT_FIRST, REPORT_EVERY = 10, 100
WATCH_PERIOD_S = 0.05  # the wall-clock watchdog: deadlines, stall reports, stand-ins, writer checks
#: A gap between two watchdog runs beyond this is the node itself not running (stopped with SIGSTOP,
#: starved of CPU): that time is not counted against its inputs' deadlines, and it is recorded (``stalls``).
OWN_STALL_S = 0.15
#: How long a stand-in for a rejected message waits for a plausible message of the same tick (lockstep).
#: 50 ms is less than a tick can take on a loaded 2-core machine (load 10-12): the graph's own message then
#: lost to the stand-in. Well below the nodes' 1 s stall report, so no node is blamed meanwhile. (It was
#: raised as a suspected cause of rejected_command_stream's tilt_limit; that persists: docs/faults.md.)
STAND_IN_WAIT_S = 0.25
#: Watchdog runs between two looks at the writers of one of the node's input topics, in turn
#: (quad_common.writers): a graph query costs up to 0.6 ms, and a tick must not wait for many at once.
WRITER_CHECK_EVERY = 2
#: A lockstep gate drops a message stamped more than this many outer periods past its next tick.
GATE_HORIZON_OUTER_PERIODS = 4


class _Unavailable:
    """Stands in a tick's inputs for an input whose message was rejected before any good one came."""

    def __repr__(self) -> str:
        return "UNAVAILABLE"


UNAVAILABLE = _Unavailable()


class Sample(NamedTuple):
    """An input message decoded by quad_common.cdr: its header stamp and its values, flat, in the order
    of the topic's field table (quad_common.validation); a reference: one 15-tuple per point."""

    stamp_ns: int
    values: tuple | list

_PARAM_TYPES = {
    float: Parameter.Type.DOUBLE,
    int: Parameter.Type.INTEGER,
    bool: Parameter.Type.BOOL,
    str: Parameter.Type.STRING,
}


def _descriptor(p, read_only: bool = True) -> ParameterDescriptor:
    d = ParameterDescriptor(description=f"{p.description} ({p.rule()})", read_only=read_only)
    if p.kind is float:  # the range as checked (quad_common.params: within the project-wide magnitudes)
        low, _, high, _ = p.effective_range()
        d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    if p.kind is int and p.low is not None and p.high is not None:
        d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
    return d


def declare_schema(node: Node, schema: ParamSchema, mutable=lambda name: False) -> dict:
    """Declare every parameter of ``schema`` (typed, described; read-only while running unless
    ``mutable(name)``) and return the validated values. Raises ParameterError naming the node, parameter
    and rule."""
    raw = {}
    for p in schema.params:
        if p.kind is list:
            ptype = Parameter.Type.STRING_ARRAY if p.item is str else Parameter.Type.DOUBLE_ARRAY
        else:
            ptype = _PARAM_TYPES[p.kind]
        descriptor = _descriptor(p, read_only=not mutable(p.name))
        # A parameter with a default (a law's gain, quad_common.gains) is declared with it: a file may leave
        # it out, and the node then holds (and reports) the shipped value.
        initial = ptype if p.default is None else (list(p.default) if p.kind is list else p.default)
        try:
            node.declare_parameter(p.name, initial, descriptor)
        except Exception as err:  # rclpy raises several types for a wrongly typed override
            raise ParameterError(p.name, f"has the wrong type: {err}", node=node.get_name()) from None
        try:
            value = node.get_parameter(p.name).value
        except ParameterUninitializedException:
            value = None
        if value is None and p.kind is list:
            # A ROS parameter file cannot carry an empty array (it has no type), so rcl drops it: an absent
            # list is empty (the bring-up validated the full file before starting us). Declared without a
            # value it would be "not set": the parameter services then answer a get with nothing at all and
            # a set with "no such parameter". Declare it again with the empty list (rclpy can type an empty
            # list only dynamically; the schema still checks every change).
            _redeclare_empty(node, p.name, descriptor)
            value = []
        if value is None:
            raise ParameterError(p.name, f"is missing (expected {p.rule()}: {p.description})", node=node.get_name())
        if p.kind is list:
            value = list(value)
        raw[p.name] = value
    return schema.validate(raw, node=node.get_name())


def _redeclare_empty(node: Node, name: str, descriptor: ParameterDescriptor) -> None:
    read_only, descriptor.read_only = descriptor.read_only, False  # rclpy refuses to undeclare a read-only one
    node.undeclare_parameter(name)
    descriptor.read_only, descriptor.dynamic_typing = read_only, True
    descriptor.type = 0
    # ignore_override: the file's `name: []` is an override rcl could not type (NOT_SET), which would win.
    node.declare_parameter(name, [], descriptor, ignore_override=True)


class QuadNode(Node):
    """Base of every graph node."""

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
        self._stalled_since_last_watch = False  # a real stall: its queued inputs are not handled yet
        self.running = False  # set once the first tick's inputs arrived

    # Topics ------------------------------------------------------------------------------------------

    def publisher(self, topic: Topic):
        pub = self.create_publisher(messages_type(topic), topic.name, to_rclpy_qos(topic.qos))
        self._publishers_by_topic[topic.name] = (topic, pub)
        self._topic_names[pub] = topic.name
        return pub

    def publish(self, pub, msg) -> None:
        pub.publish(msg)
        self.published[self._topic_names.get(pub) or pub.topic_name] += 1

    def subscribe(self, topic: Topic, callback, raw: bool = False, on_rejected=None):
        """Subscribe ``callback``; a topic of the plausibility table has each message checked first, and a
        rejected one goes to ``on_rejected(msg)`` (if given) instead, after it is counted and reported.

        A topic whose type ``quad_common.cdr`` decodes arrives as a :class:`Sample` (its stamp and its
        values, read straight from the serialized bytes) instead of a message object: rclpy's conversion
        to Python objects cost 55 us per Odometry and 116 us per reference message, the decode 5 and
        38 us. A message that does not decode is counted and reported like an implausible one."""
        decode = None if raw else cdr.DECODERS.get(topic.type_name)
        checker = MessageCheck(topic.name, self.bounds) if topic.name in TOPIC_FIELDS and not raw else None
        if decode is not None:
            check_values = checker.check_values if checker is not None else None

            def read(data):
                """(the Sample or None, a Rejection or None)"""
                try:
                    sample = Sample(*decode(data))
                except cdr.CdrError as err:
                    try:  # the stamp may still say which tick the broken message was for
                        stamped = Sample(cdr.stamp_ns(data), ())
                    except cdr.CdrError:
                        stamped = None
                    return stamped, Rejection("(message)", f"{len(data)} bytes", f"malformed: {err}")
                return sample, (check_values(sample.values) if check_values is not None else None)
        else:
            check = checker.check if checker is not None else None

            def read(msg):
                return msg, (check(msg) if check is not None else None)

        def on_message(msg, _name=topic.name):
            self.received[_name] += 1
            item, bad = read(msg)
            if bad is not None:
                self.reject(_name, item, bad)
                if item is not None and on_rejected is not None:
                    on_rejected(item)
                return
            callback(item)
        subscription = self.create_subscription(messages_type(topic), topic.name, on_message,
                                                to_rclpy_qos(topic.qos), raw=raw or decode is not None)
        self._subscribed[topic.name] = subscription
        return subscription

    def reject(self, topic_name: str, msg, rejection) -> None:
        """Count an implausible message and report it (the first REPORT_FIRST, then every REPORT_EVERY-th)."""
        self.rejected[topic_name] += 1
        n = self.rejected[topic_name]
        if n <= REPORT_FIRST or n % REPORT_EVERY == 0:
            tick = self.tick_of(msg) if isinstance(msg, Sample) or hasattr(msg, "header") else -1  # None: no stamp
            self.report("warn", "rejected_input", topic=topic_name, field=rejection.field, value=rejection.value,
                        reason=rejection.reason, tick=tick, count=n)

    def tick_gate(self, required, on_complete, trigger: str, step: int = 1) -> TickGate:
        """This node's TickGate: lockstep or real time per ``graph.mode``, bounded to a horizon, and wired to
        count drops and declare lost inputs (``graph.rejection_limit``, ``graph.realtime_input_deadline_s``)."""
        return TickGate(required, on_complete, realtime=not self.lockstep, trigger=trigger, step=step,
                        horizon=GATE_HORIZON_OUTER_PERIODS * self.timing.outer_every,
                        streak_limit=self.params["graph.rejection_limit"],
                        stale_after=int(round(self.params["graph.realtime_input_deadline_s"]
                                              * self.timing.inner_rate_hz)),
                        on_dropped=self._on_dropped, on_lost=self._on_lost_input)

    def _on_dropped(self, name: str, tick: int) -> None:
        topic = self.input_topics[name].name if name in self.input_topics else name
        self.dropped[topic] += 1
        n = self.dropped[topic]
        if n <= REPORT_FIRST or n % REPORT_EVERY == 0:
            self.report("warn", "dropped_input", topic=topic, tick=tick, next_tick=self.last_tick + 1, count=n,
                        reason="stamped beyond the tick gate's horizon")

    def _on_lost_input(self, name: str, reason: str) -> None:
        """An input went bad for good (rejected tick after tick, or stale in real time): the plant runs its
        failsafe on this report and names the input's publisher."""
        topic = self.input_topics[name] if name in self.input_topics else None
        topic_name = topic.name if topic is not None else name
        publisher = topic.publisher if topic is not None else ""
        episodes = [e for e in self.lost_inputs if e["topic"] == topic_name]
        if episodes:  # reported once (the plant acts on the first); later episodes are only counted
            episodes[0]["episodes"] += 1
            return
        self.lost_inputs.append({"topic": topic_name, "publisher": publisher, "reason": reason,
                                 "tick": self.last_tick + 1, "episodes": 1})
        self.get_logger().error(f"input {topic_name} lost ({reason}); its publisher is {publisher}")
        self.report("error", "input_lost", topic=topic_name, publisher=publisher, reason=reason,
                    tick=self.last_tick + 1)

    def law_output(self, k: int, compute, law: str = ""):
        """``compute()`` (one step of the node's law), checked: a result with a non-finite number, or an
        arithmetic error, is counted, reported on /diagnostics (``law_failure``, first REPORT_FIRST then
        every REPORT_EVERY-th) and returned as None, and the caller publishes its safe output instead. A
        law cannot put a non-finite value on the bus this way, nor fail without saying so;
        ``graph.rejection_limit`` failures in a row are reported as ``law_lost`` (the plant's failsafe)."""
        try:
            out = compute()
            bad = first_non_finite(out)
        except Exception as err:  # noqa: BLE001 - a law (a plugin's too) failing in any way is a law failure
            out, bad = None, f"{type(err).__name__}: {err}"
        if bad is None:
            self._law_streak = 0
            return out
        self.law_failures += 1
        self._law_streak += 1
        limit = self.params["graph.rejection_limit"]
        n = self.law_failures
        if n <= REPORT_FIRST or n % REPORT_EVERY == 0 or self._law_streak == limit:
            self.report("error", "law_failure", law=law, tick=k, reason=bad, count=n, streak=self._law_streak)
        if self._law_streak == limit:
            self.get_logger().error(f"law {law} failed {limit} ticks in a row (last: {bad})")
            self.report("error", "law_lost", law=law, tick=k, reason=bad, streak=self._law_streak)
        return None

    def gate_input(self, name: str, topic: Topic, tick_offset: int = 0) -> None:
        """Feed ``topic`` into ``self.gate`` as input ``name`` (a message stamped k serves tick
        k + tick_offset). A rejected message is replaced for its tick by the last good one (or
        UNAVAILABLE): the tick still completes, lockstep goes on."""
        self.input_topics[name] = topic
        self.gate.inputs.add(name)

        def good(msg):
            self.last_good[name] = msg
            self.gate.put(name, self.tick_of(msg) + tick_offset, msg)

        def rejected(msg):
            self.gate.substitute(name, self.tick_of(msg) + tick_offset, self.last_good.get(name, UNAVAILABLE))

        self.subscribe(topic, good, on_rejected=rejected)

    def expected_subscribers(self, topic: Topic) -> int:
        if "*" in topic.subscribers:  # /clock: every node's time source (and the recorder)
            uses_sim_time = self.get_parameter("use_sim_time").value
            return len(self.graph_nodes) - (0 if uses_sim_time else 1)
        announced = self.optional_subscribers.get(topic.name, ())
        return sum(1 for n in topic.subscribers + tuple(announced) if n in self.graph_nodes)

    def note_optional_subscriptions(self, status) -> None:
        """From another node's ``ready`` report (DiagnosticStatus): the optional subscriptions it has,
        which this node's publishers then wait for too (Topic.optional_subscribers)."""
        from quad_common.topics import BY_NAME

        for kv in status.values:
            if kv.key == "subscribes":
                for name in filter(None, kv.value.split(",")):
                    if name in BY_NAME and status.name in BY_NAME[name].optional_subscribers:
                        self.optional_subscribers.setdefault(name, set()).add(status.name)

    def unconnected(self) -> list[str]:
        """Publishers still short of their expected subscribers, as 'topic (matched/expected)'."""
        out = []
        for topic, pub in self._publishers_by_topic.values():
            expected, matched = self.expected_subscribers(topic), pub.get_subscription_count()
            if matched < expected:
                out.append(f"{topic.name} ({matched}/{expected})")
        return out

    # Life cycle --------------------------------------------------------------------------------------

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

    def tick_of(self, msg) -> int:
        """The tick a stamped message (or a decoded :class:`Sample`) belongs to."""
        if isinstance(msg, Sample):
            return self.timing.tick_of_ns(msg.stamp_ns)
        return self.timing.tick_of_ns(messages.stamp_ns(msg.header.stamp))

    def waiting_for(self) -> list[str]:
        """Topics the node is waiting for (for deadline reports): what its tick gate still lacks."""
        gate = getattr(self, "gate", None)
        if gate is None:
            return []
        return [self.input_topics[n].name if n in self.input_topics else n for n in gate.missing()]

    def arm_deadline(self) -> None:
        """Start the input deadline now (the plant does so when it publishes tick 0)."""
        self.running = True
        self._last_progress_ns = self._awaited_since_ns = self._steady.now().nanoseconds

    def _watch(self) -> None:
        now = time.monotonic_ns()
        late, self._last_watch_ns = now - self._last_watch_ns - int(WATCH_PERIOD_S * 1e9), now
        if late > 0:  # the watchdog itself ran late: this node was not running
            self._own_stall(late)
        if self.status is not None:
            return
        gate = getattr(self, "gate", None)
        if gate is not None and self.lockstep:
            gate.apply_stand_ins(now - int(STAND_IN_WAIT_S * 1e9))
        self._watch_runs += 1
        # Once the graph ticks (the node's first tick came): by then every writer of the run exists.
        if self.running and self._watch_runs % WRITER_CHECK_EVERY == 0:
            self._check_writers()
        if not self._ready_sent:
            unconnected = self.unconnected()
            if not unconnected:
                self._ready_sent = True
                extra = {"subscribes": ",".join(self.optional_subscriptions)} if self.optional_subscriptions else {}
                self.report("ok", "ready", **extra)
                self.on_ready()
            elif (self._steady.now().nanoseconds - self._created_ns) * 1e-9 > self.params["graph.startup_timeout_s"]:
                self.finish("startup_timeout", f"publishers without their subscribers: {', '.join(unconnected)}",
                            EXIT_FAULT)
            return
        self.on_watch()
        if self.lockstep and self.running and self.status is None:
            now = self._steady.now().nanoseconds
            idle_s = (now - self._last_progress_ns) * 1e-9
            awaited_s = (now - self._awaited_since_ns) * 1e-9
            # Right after a stall of its own the node reports nothing: the inputs that came meanwhile wait
            # in its queue, handled before the next watchdog run, which then reports only what is missing.
            just_stalled, self._stalled_since_last_watch = self._stalled_since_last_watch, False
            if (awaited_s > STALL_REPORT_FRACTION * self.params["graph.input_timeout_s"] and not just_stalled
                    and self._stall_reported_tick != self.last_tick):
                self._stall_reported_tick = self.last_tick
                self.report("warn", "waiting", tick=self.last_tick + 1, missing=",".join(self.waiting_for()))
            if idle_s > self.params["graph.input_timeout_s"]:
                missing = ", ".join(self.waiting_for()) or "its inputs"
                self.finish("input_timeout", f"no {missing} for tick {self.last_tick + 1} within "
                            f"{self.params['graph.input_timeout_s']} s", EXIT_FAULT)

    def _own_stall(self, stalled_ns: int) -> None:
        """This node did not run for ``stalled_ns`` (its watchdog came that late): the time is not its
        inputs' fault, so the deadlines move on by as much; a stall beyond OWN_STALL_S is also recorded
        and reported."""
        self._last_progress_ns += stalled_ns
        self._created_ns += stalled_ns
        self.on_own_stall(stalled_ns)
        stalled_s = stalled_ns * 1e-9
        if stalled_s < OWN_STALL_S:
            return
        self._stalled_since_last_watch = True
        self.stalls["count"] += 1
        self.stalls["total_s"] = round(self.stalls["total_s"] + stalled_s, 3)
        self.stalls["max_s"] = round(max(self.stalls["max_s"], stalled_s), 3)
        self.get_logger().warning(f"this node did not run for {stalled_s:.2f} s (stopped or starved)")
        if rclpy.ok() and self._ready_sent:
            self.report("warn", "stalled", duration_s=round(stalled_s, 3), tick=self.last_tick + 1)

    def on_own_stall(self, stalled_ns: int) -> None:
        """Hook: the node itself did not run for ``stalled_ns`` (see _own_stall)."""

    def _check_writers(self) -> None:
        from quad_common.writers import WriterWatch

        if self._writers is None:
            self._writers = WriterWatch(self, self._subscribed, self.graph_nodes)
        for writer in self._writers.check(self._writers.next_topics(self._watch_runs // WRITER_CHECK_EVERY)):
            self.get_logger().error(f"foreign writer on {writer.topic}: node {writer.node!r} (gid {writer.gid}); "
                                    "the topic table names another publisher")
            self.report("error", "foreign_publisher", **writer.as_dict())

    def on_ready(self) -> None:
        """Hook: the node's publishers are connected."""

    def on_watch(self) -> None:
        """Hook: called on the wall-clock watchdog (every 50 ms) once ready."""

    def wait_for_delivery(self, timeout_s: float = 2.0) -> bool:
        """Wait (at most ``timeout_s`` in all) until the matched subscribers of every reliable topic have
        acknowledged what this node published; False on a timeout. A node that exits right after its
        last publish (the plant, at the end of a run) would otherwise take those messages with it."""
        from rclpy.duration import Duration

        deadline = self._steady.now().nanoseconds + int(timeout_s * 1e9)
        delivered = True
        # Every publisher gets its wait: one whose reader is gone (the plant's /diagnostics subscription
        # after the plant exited) must not cut short the wait of the others.
        ordered = sorted(self._publishers_by_topic.values(), key=lambda tp: tp[0] is DIAGNOSTICS)  # data first
        for _, pub in ordered:
            left = max(deadline - self._steady.now().nanoseconds, 1)
            delivered = pub.wait_for_all_acked(Duration(nanoseconds=left)) and delivered
        return delivered

    # Runtime changes -----------------------------------------------------------------------------------

    def is_mutable(self, name: str) -> bool:
        """Which parameters may change while running: the active law's name and every law's gains."""
        if self.registry is None:
            return False
        return name == "controller" or name in self.mutable_extra or \
            any(name.startswith(law + ".") for law in self.registry.names)

    def enable_switching(self, dt: float):
        """Preload every law of the node's loop and accept validated runtime changes (``dt``: the loop's
        sample interval, for the trial of a law before it takes over)."""
        from rcl_interfaces.msg import SetParametersResult

        from quad_common.laws import LawSwitcher

        self.switcher = LawSwitcher(self.registry, SHARED_SCHEMA + self.registry_schema(), self.params, dt=dt)
        self._reverting = False

        def on_set(parameters):
            if self._reverting:  # the node itself, putting a refused switch's parameters back
                return SetParametersResult(successful=True)
            changes = {p.name: list(p.value) if isinstance(p.value, (list, tuple)) or hasattr(p.value, "typecode")
                       else p.value for p in parameters}
            refused = [n for n in changes if not self.is_mutable(n)]
            if refused:
                return SetParametersResult(successful=False, reason=f"'{refused[0]}' is read-only while running")
            if self.status is not None:
                return SetParametersResult(successful=False, reason=f"the node has ended ({self.status}): "
                                           "no change is taken")
            try:
                self.switcher.request(changes)
            except ParameterError as err:
                return SetParametersResult(successful=False, reason=str(err))
            return SetParametersResult(successful=True)

        self.add_on_set_parameters_callback(on_set)

    def registry_schema(self) -> ParamSchema:
        raise NotImplementedError

    def apply_switch(self, k: int, previous_output=None, inputs=None, align: bool = True):
        """At the tick boundary of tick k: scheduled changes, then any pending change (the law switched to
        is tried, then aligned to ``previous_output`` with this tick's ``inputs``); reports a switch.
        Returns the record of a switch that took effect, None otherwise. A refused switch (its law failed
        the trial) is reported (``switch_refused``, level error) and its parameters are put back, so
        that the node's parameters keep saying which law flies."""
        self.switcher.due(self.timing.tick_time(k))
        record = self.switcher.apply_pending(k, previous_output, inputs, align)
        if record is None:
            return None
        if "refused" in record:
            self.get_logger().error(f"switch to {record['refused']} refused: {record['reason']}")
            self.report("error", "switch_refused", time=self.timing.tick_time(k), **record)
            self._revert(sorted({name for change in record["requests"] for name in change}))
            return None
        self.params = self.switcher.values
        self.report("ok", "switch", time=self.timing.tick_time(k), **record)
        return record

    def _revert(self, names) -> None:
        self._reverting = True
        try:
            self.set_parameters([Parameter(name, value=self.switcher.values[name]) for name in names])
        finally:
            self._reverting = False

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


class TickGate:
    """Collects the inputs of each tick and fires once a tick's required inputs are all present.

    ``required(tick)`` names the inputs a tick needs; callers ``put(name, tick, msg)`` with the tick a
    message *serves* (the observer files the wrench stamped k-1 under tick k). Ticks fire in increasing
    order, each ``step`` ticks after the previous one (the outer loops' gates step by the outer period).
    In real-time mode nothing waits: ``put`` of the ``trigger`` input fires at once with the
    latest message of every other input.

    Bounded: a message stamped more than ``horizon`` ticks past the next tick is dropped and counted
    (``on_dropped(name, tick)``), so a flood of future-stamped messages can neither grow the queue nor
    slow each insert down (lockstep messages are never more than about one outer period ahead).

    ``substitute`` stands in for a rejected message. In lockstep it does not fire the tick at once: the
    stand-in waits until :meth:`apply_stand_ins` (the node's watchdog, ``STAND_IN_WAIT_S`` later), and a
    plausible message of the same tick that arrives meanwhile, before or after the rejected one, wins.

    Lost inputs (``on_lost(name, reason)``, once until the input recovers): ``streak_limit`` ticks in a
    row served by a stand-in (lockstep) or rejected messages in a row (real time); and in real time an
    input whose latest message is more than ``stale_after`` ticks older than the trigger's."""

    def __init__(self, required, on_complete, realtime: bool = False, trigger: str | None = None, step: int = 1,
                 horizon: int | None = None, streak_limit: int | None = None, stale_after: int | None = None,
                 on_dropped=None, on_lost=None):
        self.required = required
        self.on_complete = on_complete
        self.realtime = realtime
        self.trigger = trigger
        self.step = step
        self.horizon = horizon
        self.streak_limit = streak_limit
        self.stale_after = stale_after
        self.on_dropped = on_dropped or (lambda name, tick: None)
        self.on_lost = on_lost or (lambda name, reason: None)
        self.inputs: set[str] = set()  # every input fed to the gate (gate_input adds them)
        self.pending: dict[int, dict[str, object]] = {}
        self._substituted: set[tuple[int, str]] = set()  # (tick, name) filled by a stand-in
        self._stand_ins: dict[tuple[int, str], tuple[object, int]] = {}  # waiting: (msg, arrival ns)
        self.streaks: dict[str, int] = {}
        self.lost: set[str] = set()
        self.latest: dict[str, object] = {}
        self.latest_tick: dict[str, int] = {}
        self._first_trigger: int | None = None
        self.fired = -step  # the first tick is 0
        self._next_since_ns = time.monotonic_ns()  # when the next tick became the next one

    def _beyond_horizon(self, name: str, tick: int) -> bool:
        if self.horizon is not None and tick > self.fired + self.step + self.horizon:
            self.on_dropped(name, tick)
            return True
        return False

    def _count(self, name: str, rejected: bool) -> None:
        if not rejected:
            self.streaks[name] = 0
            self.lost.discard(name)
            return
        self.streaks[name] = n = self.streaks.get(name, 0) + 1
        if self.streak_limit is not None and n >= self.streak_limit and name not in self.lost:
            self.lost.add(name)
            self.on_lost(name, f"{n} {'messages' if self.realtime else 'ticks'} in a row rejected")

    def put(self, name: str, tick: int, msg) -> None:
        if self.realtime:
            self.latest[name] = msg
            self.latest_tick[name] = tick
            self._count(name, rejected=False)
            if name == self.trigger:
                self._check_stale(tick)
                self.on_complete(tick, dict(self.latest))
            return
        if tick <= self.fired or self._beyond_horizon(name, tick):
            return  # a late duplicate for a tick already served, or a stray far ahead
        inputs = self.pending.setdefault(tick, {})
        if name in inputs and (tick, name) not in self._substituted:
            return  # a duplicate: the first plausible message of a tick is the one used
        self._substituted.discard((tick, name))
        self._stand_ins.pop((tick, name), None)
        inputs[name] = msg
        self._fire_ready()

    def substitute(self, name: str, tick: int, msg) -> None:
        if self.realtime:
            self._count(name, rejected=True)
            if name == self.trigger:
                self.on_complete(tick, {**self.latest, name: self.latest.get(name, msg)})
            return
        if tick <= self.fired or self._beyond_horizon(name, tick) or name in self.pending.get(tick, {}):
            return
        self._stand_ins.setdefault((tick, name), (msg, time.monotonic_ns()))

    def apply_stand_ins(self, waited_since_ns: int | None = None) -> None:
        """Fill the next tick's inputs that are still missing with their stand-ins, if each has waited
        since before ``waited_since_ns`` (None: at once) both as a stand-in and as the next tick's gap,
        and fire what is complete. Only the next tick: a stand-in for a tick further ahead must not be
        in place when that tick's plausible message is merely not there yet."""
        if not self._stand_ins:
            return
        tick = self.fired + self.step
        for (stand_tick, name), (msg, arrival) in list(self._stand_ins.items()):
            if stand_tick != tick:
                continue
            if waited_since_ns is not None and max(arrival, self._next_since_ns) >= waited_since_ns:
                continue
            del self._stand_ins[(stand_tick, name)]
            inputs = self.pending.setdefault(tick, {})
            if name not in inputs:
                inputs[name] = msg
                self._substituted.add((tick, name))
        self._fire_ready()

    def _check_stale(self, tick: int) -> None:
        if self._first_trigger is None:
            self._first_trigger = tick
        if self.stale_after is None:
            return
        for name in self.inputs - {self.trigger}:
            age = tick - self.latest_tick.get(name, self._first_trigger)
            if age > self.stale_after and name not in self.lost:
                self.lost.add(name)
                self.on_lost(name, f"no new message for {age} ticks")

    def _fire_ready(self) -> None:
        while self.pending:
            tick = min(self.pending)
            inputs = self.pending[tick]
            # Only the next tick in sequence fires: a message stamped ahead (a stray or injected one) waits
            # for its turn instead of making the gate skip the ticks in between.
            if tick != self.fired + self.step or any(n not in inputs for n in self.required(tick)):
                return
            del self.pending[tick]
            self.fired = tick
            self._next_since_ns = time.monotonic_ns()
            for name in inputs:
                self._count(name, rejected=(tick, name) in self._substituted)
            if self._substituted:
                self._substituted = {entry for entry in self._substituted if entry[0] > tick}
            if self._stand_ins:
                self._stand_ins = {key: v for key, v in self._stand_ins.items() if key[0] > tick}
            self.on_complete(tick, inputs)

    def missing(self) -> list[str]:
        """Inputs the oldest pending tick still lacks (or the next tick's, if nothing is pending)."""
        tick = self.fired + self.step
        have = self.pending.get(tick, {})
        return [n for n in self.required(tick) if n not in have]


def suspect_node(topic_name: str, waiting: dict[str, list[str]], alive: str = "plant") -> str:
    """Which node most likely stopped, seen from a node (``alive``) stalled waiting for ``topic_name``.

    ``waiting`` maps the nodes that reported ``waiting`` during the stall to the topics they lack. Start
    at the topic's publisher and search upstream, breadth first, through the publishers of what each
    waiting node lacks (other than ``alive``, which is evidently running): the first node found that
    sent no report is dead or hung. If every node found is waiting, the topic's publisher is named.
    Pure (topic table only)."""
    from quad_common.topics import BY_NAME

    first = BY_NAME[topic_name].publisher
    queue, seen = [first], {first}
    while queue:
        node = queue.pop(0)
        if node not in waiting:
            return node
        for topic in waiting[node]:
            upstream = BY_NAME[topic].publisher if topic in BY_NAME else None
            if upstream is not None and upstream != alive and upstream not in seen:
                seen.add(upstream)
                queue.append(upstream)
    return first


def any_unavailable(inputs: dict) -> bool:
    """Whether a tick's inputs hold an UNAVAILABLE stand-in (a rejected first message)."""
    return any(v is UNAVAILABLE for v in inputs.values())


def message_class(type_name: str):
    """The Python class of a ROS interface name, e.g. 'nav_msgs/msg/Odometry'.

    Raises:
        LookupError: the name is not ``pkg/msg/Type``, or no installed package provides it.
    """
    import importlib

    parts = type_name.split("/")
    if len(parts) != 3 or not all(parts):
        raise LookupError(f"{type_name!r} is not a ROS interface name (pkg/msg/Type)")
    package, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError):
        raise LookupError(f"message type {type_name} is not installed (no Python module {package}.{kind} "
                          f"with {name})") from None


def messages_type(topic: Topic):
    """The message class of a topic's type name."""
    return message_class(topic.type_name)


def run_node(node_class, argv=None) -> int:
    """Entry point body: init, spin with the EventsExecutor until the node finishes or is signalled,
    wait until what it published is delivered, write the exit summary, shut down. Returns the process
    exit code.

    SIGINT and SIGTERM end the spin without shutting the ROS context down first (rclpy's own handlers
    would), so a node stopped by Ctrl-C still hands its last messages to the recorder: nothing it
    counted as published is lost. The summary says which signal stopped it. A second signal stops at
    once. The parameter services run on a thread of their own (quad_common.param_services)."""
    import signal

    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    from quad_common.param_services import ParameterServer

    rclpy.init(args=argv if argv is not None else sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    server = None
    code = EXIT_OK
    signals: list[int] = []

    def on_signal(signum, frame):
        if signals:
            raise KeyboardInterrupt
        signals.append(signum)
        if node is not None and not node.done.done():
            node.stop_by_signal(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            node = node_class()
        except ParameterError as err:
            print(f"{node_class.__name__}: parameter error: {err}", file=sys.stderr)
            return EXIT_PARAMETERS
        server = ParameterServer()
        server.serve(node)
        executor = EventsExecutor()
        executor.add_node(node)
        try:
            # With no timeout, the EventsExecutor of rclpy 7.1 never returns and busy-waits even after
            # the future completes (measured); a bounded wait in a loop returns as soon as it does.
            while rclpy.ok() and not node.done.done() and not signals:
                executor.spin_until_future_complete(node.done, timeout_sec=0.5)
        except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
            pass
        code = node.exit_code
        if code != EXIT_OK:
            node.get_logger().error(f"{node.status}: {node.status_detail}")
        if rclpy.ok():
            try:
                if not node.wait_for_delivery():
                    node.get_logger().warning("exiting with published messages not acknowledged by all subscribers")
            except Exception as err:  # never fatal: the summary still gets written
                node.get_logger().warning(f"could not wait for delivery: {err}")
        node.write_summary()
    finally:
        if server is not None:
            server.stop()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


def main_for(node_class):
    """A console-script ``main`` for a node class."""
    def main(argv=None):
        sys.exit(run_node(node_class, argv))
    return main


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
