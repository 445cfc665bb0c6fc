"""quad_common.writers without ROS: which writers are foreign, and how soon a nameless one is judged."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from quad_common import writers
from quad_common.writers import UNKNOWN_NODE, UNNAMED_CONFIRM_S, UNNAMED_LAST_S, WriterWatch

GRAPH = ("plant", "reference", "altitude_controller", "position_controller", "disturbance_observer",
         "attitude_controller", "recorder")
# What the attitude controller reads (its watch's topics, in the order it subscribes).
TOPICS = ("/quad/odom", "/quad/reference", "/quad/cmd/accel_z", "/quad/cmd/accel_xy", "/quad/disturbance_estimate")


@dataclass
class Info:  # the fields of rclpy's TopicEndpointInfo that the watch reads
    node_name: str
    endpoint_gid: bytes
    node_namespace: str = "/"


class Subscription:
    def __init__(self):
        self.matched = 1

    def get_publisher_count(self) -> int:
        return self.matched


class Graph:
    """A node's view of the graph cache: writers per topic, and how many each subscription matched."""

    def __init__(self):
        owners = {"/quad/odom": "plant", "/quad/reference": "reference", "/quad/cmd/accel_z": "altitude_controller",
                  "/quad/cmd/accel_xy": "position_controller", "/quad/disturbance_estimate": "disturbance_observer"}
        self.writers = {t: [Info(owner, bytes([i]) * 16)] for i, (t, owner) in enumerate(owners.items())}
        self.subscriptions = {t: Subscription() for t in TOPICS}
        self.queries: list[str] = []

    def get_publishers_info_by_topic(self, topic: str):
        self.queries.append(topic)
        return list(self.writers[topic])


@pytest.fixture
def clock(monkeypatch):
    now = [100.0]
    monkeypatch.setattr(writers.time, "monotonic", lambda: now[0])
    return now


def _watch(graph: Graph) -> WriterWatch:
    return WriterWatch(graph, graph.subscriptions, GRAPH)


def test_the_graphs_own_writers_are_never_foreign(clock):
    graph = Graph()
    watch = _watch(graph)
    for _ in range(3):
        assert watch.check() == []
        clock[0] += UNNAMED_LAST_S
    assert watch.found == []


def test_an_outsider_is_reported_once_its_wait_is_over_and_only_once(clock):
    graph = Graph()
    watch = _watch(graph)
    graph.writers["/quad/reference"].append(Info(UNKNOWN_NODE, b"\xee" * 16))  # matched by nobody: outside
    assert watch.check(["/quad/reference"]) == []  # seen; maybe a node name not discovered yet
    clock[0] += UNNAMED_CONFIRM_S * 0.9
    assert watch.check(["/quad/reference"]) == []
    clock[0] += UNNAMED_CONFIRM_S * 0.2
    (found,) = watch.check(["/quad/reference"])
    assert (found.topic, found.node, found.gid) == ("/quad/reference", UNKNOWN_NODE, "ee" * 16)
    clock[0] += UNNAMED_LAST_S
    assert watch.check() == [] and len(watch.found) == 1


def test_a_nameless_writer_the_subscription_matched_waits_the_long_bound(clock):
    """Inside the partition (matched) and nameless: a graph writer whose name comes late, or a program the
    table does not name; only the long wait tells them apart."""
    graph = Graph()
    watch = _watch(graph)
    graph.writers["/quad/odom"].append(Info(UNKNOWN_NODE, b"\xaa" * 16))
    graph.subscriptions["/quad/odom"].matched = 2
    assert watch.check(["/quad/odom"]) == []
    clock[0] += UNNAMED_CONFIRM_S * 2
    assert watch.check(["/quad/odom"]) == []
    clock[0] += UNNAMED_LAST_S
    assert [w.gid for w in watch.check(["/quad/odom"])] == ["aa" * 16]


def test_a_writer_named_late_is_not_foreign(clock):
    graph = Graph()
    watch = _watch(graph)
    graph.writers["/quad/odom"] = [Info(UNKNOWN_NODE, b"\x00" * 16)]  # the plant's writer, name not yet known
    graph.subscriptions["/quad/odom"].matched = 1
    assert watch.check(["/quad/odom"]) == []
    graph.writers["/quad/odom"] = [Info("plant", b"\x00" * 16)]
    clock[0] += UNNAMED_LAST_S * 2
    assert watch.check(["/quad/odom"]) == []
    graph.writers["/quad/odom"] = [Info(UNKNOWN_NODE, b"\x00" * 16)]  # nameless again as its node exits
    clock[0] += UNNAMED_LAST_S * 2
    assert watch.check(["/quad/odom"]) == []


def test_a_topic_with_an_unjudged_writer_is_looked_at_every_run(clock):
    """The watch looks at one topic per run in turn, and also at every topic whose nameless writer is
    waiting to be judged: judged on the first run after its wait, not a whole round later."""
    graph = Graph()
    watch = _watch(graph)
    rounds = [watch.next_topics(run) for run in range(len(TOPICS))]
    assert rounds == [[t] for t in TOPICS]
    graph.writers["/quad/cmd/accel_xy"].append(Info(UNKNOWN_NODE, b"\xee" * 16))
    run = 3  # the run that looks at /quad/cmd/accel_xy in turn sees it first
    assert watch.check(watch.next_topics(run)) == []
    reported_at = None
    while reported_at is None:
        run += 1
        clock[0] += 0.125  # a binary fraction: no rounding at the wait's end
        topics = watch.next_topics(run)
        assert "/quad/cmd/accel_xy" in topics and topics[0] == TOPICS[run % len(TOPICS)]
        if watch.check(topics):
            reported_at = run
    assert reported_at - 3 == UNNAMED_CONFIRM_S / 0.125
    assert watch.next_topics(reported_at + 1) == [TOPICS[(reported_at + 1) % len(TOPICS)]]  # judged: back to turns
