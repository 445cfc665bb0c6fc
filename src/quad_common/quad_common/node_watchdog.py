"""Start-up handshake and watchdog, mixed into quad_common.node_support.QuadNode.

Start-up: a node is *connected* when each of its publishers has matched every subscriber the topic
table expects among ``graph.nodes``. Reliable writers resend to matched readers, so from then on nothing
it publishes is lost. It then announces ``ready`` on /diagnostics (which the plant subscribes to, so the
announcement is itself delivered reliably); the plant starts ticking once every node of the run is ready
and its own publishers are connected.

Deadlines run on the wall clock (a steady-time timer), so a node notices a dead peer even though
simulation time has stopped. A lockstep node stalled for ``STALL_REPORT_FRACTION`` of
``graph.input_timeout_s`` says so once on /diagnostics (``waiting``, with the topics it lacks): the plant
follows these reports to name the node that stopped (:func:`suspect_node`, docs/faults.md)."""

from __future__ import annotations

import time

import rclpy

from quad_common.node_runner import EXIT_FAULT
from quad_common.shared_params import STALL_REPORT_FRACTION
from quad_common.topics import DIAGNOSTICS, Topic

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


class StartupWatchdog:
    """The handshake (``ready`` once connected) and the wall-clock watchdog: deadlines, stall reports,
    stand-ins, writer checks."""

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
        # The watchdog itself ran late: this node was not running. Right after a real stall of its own it
        # reports no waiting: the inputs that came meanwhile wait in its queue, handled before the next run.
        just_stalled = late > 0 and self._own_stall(late)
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
            if (awaited_s > STALL_REPORT_FRACTION * self.params["graph.input_timeout_s"] and not just_stalled
                    and self._stall_reported_tick != self.last_tick):
                self._stall_reported_tick = self.last_tick
                self.report("warn", "waiting", tick=self.last_tick + 1, missing=",".join(self.waiting_for()))
            if idle_s > self.params["graph.input_timeout_s"]:
                missing = ", ".join(self.waiting_for()) or "its inputs"
                self.finish("input_timeout", f"no {missing} for tick {self.last_tick + 1} within "
                            f"{self.params['graph.input_timeout_s']} s", EXIT_FAULT)

    def _own_stall(self, stalled_ns: int) -> bool:
        """This node did not run for ``stalled_ns`` (its watchdog came that late): the time is not its
        inputs' fault, so the deadlines move on by as much; a stall beyond OWN_STALL_S is also recorded
        and reported. True for such a stall."""
        self._last_progress_ns += stalled_ns
        self._created_ns += stalled_ns
        self.on_own_stall(stalled_ns)
        stalled_s = stalled_ns * 1e-9
        if stalled_s < OWN_STALL_S:
            return False
        self.stalls["count"] += 1
        self.stalls["total_s"] = round(self.stalls["total_s"] + stalled_s, 3)
        self.stalls["max_s"] = round(max(self.stalls["max_s"], stalled_s), 3)
        self.get_logger().warning(f"this node did not run for {stalled_s:.2f} s (stopped or starved)")
        if rclpy.ok() and self._ready_sent:
            self.report("warn", "stalled", duration_s=round(stalled_s, 3), tick=self.last_tick + 1)
        return True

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
