"""Bad input (docs/faults.md): every subscription to a topic of quad_common.validation's table checks
each message (NaN, infinity, absurd magnitude, broken structure). A rejected message is counted, reported
on /diagnostics (level warn, ``rejected_input``) and replaced, for the tick it was stamped with, by the
input's last good message, or by ``UNAVAILABLE`` when there is none yet (the node then publishes its
safe output). It never reaches a law; nor does a law's own non-finite output reach the bus
(:meth:`InputChecks.law_output`). Mixed into quad_common.node_support.QuadNode."""

from __future__ import annotations

from typing import NamedTuple

from quad_common import cdr, messages
from quad_common.law_plugins import first_non_finite
from quad_common.message_types import messages_type
from quad_common.tick_gate import UNAVAILABLE, TickGate
from quad_common.topics import Topic, to_rclpy_qos
from quad_common.validation import TOPIC_FIELDS, MessageCheck, Rejection

#: Rejections reported on /diagnostics per topic: the first ones, then every REPORT_EVERY-th (all are counted).
REPORT_FIRST, REPORT_EVERY = 10, 100
#: A lockstep gate drops a message stamped more than this many outer periods past its next tick.
GATE_HORIZON_OUTER_PERIODS = 4


class Sample(NamedTuple):
    """An input message decoded by quad_common.cdr: its header stamp and its values, flat, in the order
    of the topic's field table (quad_common.validation); a reference: one 15-tuple per point."""

    stamp_ns: int
    values: tuple | list


class InputChecks:
    """Subscriptions that check what they receive, the node's tick gate wired to count and report, and the
    law-output check."""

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

    def tick_of(self, msg) -> int:
        """The tick a stamped message (or a decoded :class:`Sample`) belongs to."""
        if isinstance(msg, Sample):
            return self.timing.tick_of_ns(msg.stamp_ns)
        return self.timing.tick_of_ns(messages.stamp_ns(msg.header.stamp))
