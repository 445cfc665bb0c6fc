"""Who writes a graph topic: the topic table names each topic's publisher, and any other writer is foreign.

rclpy 7.1 hands a subscription callback the message only (no writer identity; the EventsExecutor does not
support the message-info form at all, measured), so a node cannot tell per message who sent it. What keeps
foreign messages out is the run's DDS partition (quad_bringup.dds.run_profile_xml): a writer outside it
never matches the graph's readers. This module is the other half: the graph cache still lists every writer
of the domain, inside the partition or not, so a node (and the recorder) looks at the writers of the
topics it subscribes to and reports each one the table does not name (a ``_NODE_NAME_UNKNOWN_`` writer is
one whose participant is not in the run's partition).

A topic whose table publisher is not part of the run (``graph.nodes``: a node started alone, or fed by
``quad replay --check``) has no expected writer, and every writer is accepted.

The graph cache learns a writer (DDS endpoint discovery) and its node name (rmw's own discovery topic)
separately, so a legitimate writer shows up as ``_NODE_NAME_UNKNOWN_`` for a moment after it appears (on
a loaded machine for more than half a second, measured), and again after its node exits. So a writer seen
under an allowed name is never foreign afterwards, and a nameless one is foreign when

* it has stayed nameless for ``UNNAMED_CONFIRM_S`` and the subscription has matched fewer writers than
  the graph lists (so at least that many are outside the partition: a writer of the run's own is matched
  as soon as it exists), or
* it has stayed nameless for ``UNNAMED_LAST_S`` whatever the count (a nameless writer inside the
  partition is a program the topic table does not name either).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from quad_common.topics import BY_NAME, Topic

UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
UNNAMED_CONFIRM_S = 0.5
UNNAMED_LAST_S = 5.0


@dataclass(frozen=True)
class ForeignWriter:
    topic: str
    node: str  # the writer's node name as the graph knows it ('_NODE_NAME_UNKNOWN_' outside the partition)
    namespace: str
    gid: str  # hex

    def as_dict(self) -> dict:
        return {"topic": self.topic, "node": self.node, "namespace": self.namespace, "gid": self.gid}


def allowed_writers(topic: Topic, graph_nodes) -> set[str] | None:
    """The node names that may write ``topic`` in a run of ``graph_nodes``; None when any writer may (its
    publisher is not part of this run)."""
    if topic.publisher == "*":
        return {n for n in graph_nodes if n != "recorder"}
    return {topic.publisher} if topic.publisher in graph_nodes else None


class WriterWatch:
    """Finds foreign writers of the topics a node subscribes to, each once (``check`` returns the new ones).

    ``node`` is the rclpy node that asks the graph; ``topics`` maps the topic names it reads to its
    subscription of each (for the matched-writer count)."""

    def __init__(self, node, topics: dict, graph_nodes):
        self.node = node
        self.subscriptions = dict(topics)
        self.allowed = {}
        for name in topics:
            topic = BY_NAME.get(name)
            allowed = allowed_writers(topic, graph_nodes) if topic is not None else None
            if allowed is not None:
                self.allowed[name] = allowed
        self.seen: dict[str, ForeignWriter] = {}  # gid -> writer
        self._named: set[str] = set()  # gids seen under an allowed name: the graph's own writers
        self._unnamed_since: dict[str, float] = {}  # gid -> when it was first seen without a node name
        self._unconfirmed: dict[str, None] = {}  # topics with a nameless writer not judged yet (in order seen)

    def check(self, topics=None) -> list[ForeignWriter]:
        """The foreign writers not reported before, of ``topics`` (default: all). One graph query per topic
        (0.6 ms each on this loaded machine): a node spreads them over its watchdog runs (next_topics)."""
        new = []
        now = time.monotonic()
        for name in self.allowed if topics is None else topics:
            allowed = self.allowed[name]
            infos = self.node.get_publishers_info_by_topic(name)
            nameless = [i for i in infos if i.node_name == UNKNOWN_NODE]
            subscription = self.subscriptions.get(name)
            unmatched = len(infos) - subscription.get_publisher_count() if subscription is not None else len(infos)
            self._unconfirmed.pop(name, None)
            for info in infos:
                gid = bytes(info.endpoint_gid).hex()
                if info.node_name in allowed and info.node_namespace in ("/", ""):
                    self._named.add(gid)
                    self._unnamed_since.pop(gid, None)
                    continue
                if gid in self.seen or gid in self._named:
                    continue
                if info.node_name == UNKNOWN_NODE:
                    age = now - self._unnamed_since.setdefault(gid, now)
                    outside = unmatched >= len(nameless)  # none of the nameless ones can be matched
                    if age < (UNNAMED_CONFIRM_S if outside else UNNAMED_LAST_S):
                        self._unconfirmed[name] = None
                        continue  # maybe a writer whose node name has not been discovered yet
                writer = ForeignWriter(name, info.node_name, info.node_namespace, gid)
                self.seen[gid] = writer
                new.append(writer)
        return new

    def next_topics(self, run: int) -> list[str]:
        """The topics to look at on the ``run``-th call: one in turn (none when no topic has an owner), and
        every topic with a nameless writer not judged yet, so that it is judged as soon as its wait is over
        rather than a whole round later (a node reading six topics looked at each only every 0.6 s; a
        foreign flood of the last 1.3 s of a loaded run went unreported, measured)."""
        names = list(self.allowed)
        if not names:
            return []
        turn = names[run % len(names)]
        return [turn, *(name for name in self._unconfirmed if name != turn)]

    @property
    def found(self) -> list[dict]:
        return [w.as_dict() for w in self.seen.values()]
