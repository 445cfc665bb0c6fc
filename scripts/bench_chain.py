"""The chain benchmark of scripts/bench_graph.py: the graph's critical path as hop-nodes that do no work
(each publishes one message per tick once its tick gate has the inputs), grouped into processes as a
layout groups the graph's nodes (``CHAIN_LAYOUTS``). What a tick costs in messaging alone.

    python scripts/bench_chain.py --chain-node ROLE,... --ticks N --outer-every K --sync-dir DIR
        (one process of the chain; run_chain starts them)
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

OUTER_EVERY_DEFAULT = 5  # 500 Hz / 100 Hz


# --------------------------------------------------------------------------------------------------
# The bare chain: one process per group of hop-nodes (this script with --chain-node ROLE,...)

CHAIN_ROLES = ("observer", "attitude", "reference", "altitude", "position", "plant")  # the plant last


def chain_node_main(roles: list[str], ticks: int, outer_every: int, sync_dir: Path) -> int:
    """One process of the chain: a node per role in ``roles``, under one EventsExecutor (the chain's
    counterpart of a layout's container)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.task import Future

    rclpy.init(args=["chain"])
    done = Future()
    nodes = [chain_node(role, ticks, outer_every, sync_dir, done) for role in roles]
    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        while rclpy.ok() and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=0.5)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def chain_node(role: str, ticks: int, outer_every: int, sync_dir: Path, done):
    """The chain's node ``role``; the plant completes ``done`` after its last tick."""
    from rclpy.node import Node

    from quad_common import messages
    from quad_common.frames import OdometryFields, ReferenceSample, Wrench
    from quad_common.message_types import messages_type
    from quad_common.topics import (
        ACCEL_XY,
        ACCEL_Z,
        BODY_FRAME,
        DISTURBANCE_ESTIMATE,
        LOCKSTEP_QOS,
        ODOM,
        ODOM_OUTER,
        REFERENCE,
        WRENCH,
        to_rclpy_qos,
    )

    qos = to_rclpy_qos(LOCKSTEP_QOS)
    rate_hz = 500.0 * outer_every / OUTER_EVERY_DEFAULT

    def ns(k: int) -> int:
        return int(round(k * 1e9 / rate_hz))

    def tick_of(msg) -> int:
        return int(round(messages.stamp_ns(msg.header.stamp) * rate_hz * 1e-9))

    # (publishes: [(topic, expected subscribers)], subscribes: [(topic, input name)])
    wiring = {
        "plant": ([(ODOM, 2), (ODOM_OUTER, 3)], [(WRENCH, "wrench")]),
        "observer": ([(DISTURBANCE_ESTIMATE, 1)], [(ODOM, "odom")]),
        "reference": ([(REFERENCE, 3)], [(ODOM_OUTER, "odom_outer")]),
        "altitude": ([(ACCEL_Z, 1)], [(ODOM_OUTER, "odom"), (REFERENCE, "reference")]),
        "position": ([(ACCEL_XY, 1)], [(ODOM_OUTER, "odom"), (REFERENCE, "reference")]),
        "attitude": ([(WRENCH, 1)], [(ODOM, "odom"), (DISTURBANCE_ESTIMATE, "estimate"), (ACCEL_Z, "accel_z"),
                                     (ACCEL_XY, "accel_xy"), (REFERENCE, "reference")]),
    }
    # One message per output, built once; a tick only restamps it and changes one number.
    sample = ReferenceSample(*([0.0] * 12))
    templates = {
        ODOM.name: lambda: messages.odometry_msg(OdometryFields((0.0,) * 3, (0.0, 0.0, 0.0, 1.0), (0.0,) * 3,
                                                                (0.0,) * 3), 0),
        ODOM_OUTER.name: lambda: messages.odometry_msg(OdometryFields((0.0,) * 3, (0.0, 0.0, 0.0, 1.0), (0.0,) * 3,
                                                                      (0.0,) * 3), 0),
        DISTURBANCE_ESTIMATE.name: lambda: messages.vector3_msg(0, BODY_FRAME, 0.0, 0.0, 0.0),
        WRENCH.name: lambda: messages.wrench_msg(0, Wrench(0.0, 0.0, 0.0, 0.0)),
        REFERENCE.name: lambda: messages.reference_msg([sample] * outer_every, 0, ns(1)),
        ACCEL_Z.name: lambda: messages.accel_msg(0, 0.0, 0.0, 0.0),
        ACCEL_XY.name: lambda: messages.accel_msg(0, 0.0, 0.0, 0.0),
    }

    node = Node(f"chain_{role}")
    outputs, publishers = wiring[role]
    pubs = {t.name: (node.create_publisher(messages_type(t), t.name, qos), n, templates[t.name]()) for t, n in outputs}
    state = {"value": 0.0, "started": None}

    def send(topic, k: int, value: float = 0.0) -> None:
        pub, _, msg = pubs[topic.name]
        msg.header.stamp = messages.stamp(ns(k))
        if topic is ODOM or topic is ODOM_OUTER:
            msg.pose.pose.position.x = value
        elif topic is WRENCH:
            msg.wrench.force.z = value
        pub.publish(msg)

    if role == "plant":
        _wire_chain_plant(node, pubs, state, send, tick_of, ticks, outer_every, sync_dir, done)
    else:
        _wire_chain_hop(node, role, pubs, publishers, send, tick_of, outer_every, sync_dir)
    return node


def _wire_chain_plant(node, pubs, state, send, tick_of, ticks: int, outer_every: int, sync_dir: Path, done) -> None:
    """The chain's plant: publishes the state, takes the wrench, starts once every hop is ready."""
    from rclpy.clock import Clock, ClockType

    from quad_common.message_types import messages_type
    from quad_common.topics import LOCKSTEP_QOS, ODOM, ODOM_OUTER, WRENCH, to_rclpy_qos

    qos = to_rclpy_qos(LOCKSTEP_QOS)

    def publish_state(k: int) -> None:
        send(ODOM, k, state["value"])
        if k % outer_every == 0:
            send(ODOM_OUTER, k, state["value"])

    def on_wrench(msg) -> None:
        k = tick_of(msg)
        state["value"] += 1e-3 * msg.wrench.force.z  # the "integration"
        if k + 1 >= ticks:
            elapsed = time.perf_counter() - state["started"]
            (sync_dir / "result.json").write_text(json.dumps({"ticks": ticks, "elapsed_s": elapsed}))
            done.set_result(True)
            return
        publish_state(k + 1)

    node.create_subscription(messages_type(WRENCH), WRENCH.name, on_wrench, qos)

    def start_when_ready() -> None:
        if state["started"] is not None:
            return
        others = [r for r in CHAIN_ROLES if r != "plant"]
        if all((sync_dir / f"{r}.ready").exists() for r in others) and all(
                p.get_subscription_count() >= n for p, n, _ in pubs.values()):
            state["started"] = time.perf_counter()
            publish_state(0)

    node.create_timer(0.02, start_when_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))


def _wire_chain_hop(node, role: str, pubs, publishers, send, tick_of, outer_every: int, sync_dir: Path) -> None:
    """A hop of the chain (every role but the plant): a tick gate over its inputs, one output per tick."""
    from rclpy.clock import Clock, ClockType

    from quad_common.message_types import messages_type
    from quad_common.tick_gate import TickGate
    from quad_common.topics import (
        ACCEL_XY,
        ACCEL_Z,
        DISTURBANCE_ESTIMATE,
        LOCKSTEP_QOS,
        REFERENCE,
        WRENCH,
        to_rclpy_qos,
    )

    qos = to_rclpy_qos(LOCKSTEP_QOS)
    if role == "observer":
        def on_inputs(k, inputs):
            send(DISTURBANCE_ESTIMATE, k)
        gate = TickGate(lambda k: ("odom",), on_inputs)
    elif role == "reference":
        def on_inputs(k, inputs):
            send(REFERENCE, k)
        gate = TickGate(lambda k: ("odom_outer",), on_inputs, step=outer_every)
    elif role in ("altitude", "position"):
        out = ACCEL_Z if role == "altitude" else ACCEL_XY

        def on_inputs(k, inputs):
            send(out, k)
        gate = TickGate(lambda k: ("odom", "reference"), on_inputs, step=outer_every)
    else:  # attitude
        outer = ("odom", "estimate", "accel_z", "accel_xy", "reference")

        def on_inputs(k, inputs):
            send(WRENCH, k, 0.5 + inputs["odom"].pose.pose.position.x)
        gate = TickGate(lambda k: outer if k % outer_every == 0 else ("odom", "estimate"), on_inputs)
    for topic, name in publishers:
        node.create_subscription(messages_type(topic), topic.name,
                                 lambda m, _n=name: gate.put(_n, tick_of(m), m), qos)

    def announce_ready() -> None:
        ready = sync_dir / f"{role}.ready"
        if not ready.exists() and all(p.get_subscription_count() >= n for p, n, _ in pubs.values()):
            ready.write_text("")

    node.create_timer(0.02, announce_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))


#: The chain's hop-nodes grouped as each layout groups the graph's nodes (the recorder and the scene have no
#: hop-node: the chain is the critical path only).
CHAIN_LAYOUTS = {
    "per-node": [[r] for r in CHAIN_ROLES],
    "loops": [["observer", "attitude"], ["reference", "altitude", "position"], ["plant"]],
    "vehicle": [["observer", "attitude", "reference", "altitude", "position"], ["plant"]],
    "composed": [list(CHAIN_ROLES)],
}


def run_chain(work_dir: Path, ticks: int, outer_every: int = OUTER_EVERY_DEFAULT, timeout_s: float = 600.0,
              layout: str = "per-node") -> dict:
    from quad_bringup.dds import allocate_domain_id, graph_environment
    from quad_bringup.launcher import ProcessGroup

    sync_dir = work_dir / f"chain-{layout}-{ticks}-{outer_every}"
    sync_dir.mkdir(parents=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.monotonic()
    with allocate_domain_id() as lease, ProcessGroup(sync_dir / "logs") as group:
        env = graph_environment(int(lease))
        for roles in CHAIN_LAYOUTS[layout]:
            group.start(roles[-1], [sys.executable, str(Path(__file__).resolve()), "--chain-node", ",".join(roles),
                                    "--ticks", str(ticks), "--outer-every", str(outer_every), "--sync-dir",
                                    str(sync_dir)], env=env)
        try:
            group.wait("plant", timeout=timeout_s)
        except TimeoutError:
            pass
        failures = group.describe_failures()
        group.stop()
    wall = time.monotonic() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        result = json.loads((sync_dir / "result.json").read_text())
    except (OSError, ValueError):
        print(f"chain: no result\n{failures}", file=sys.stderr)
        return {"ticks": 0, "tick_wall_s": None, "wall_s": wall, "cpu_s": 0.0}
    return {"ticks": result["ticks"], "tick_wall_s": result["elapsed_s"], "wall_s": wall,
            "cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
            "processes": len(CHAIN_LAYOUTS[layout])}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--chain-node", required=True, help="the roles of this process, comma-separated")
    parser.add_argument("--ticks", type=int, required=True)
    parser.add_argument("--outer-every", type=int, default=OUTER_EVERY_DEFAULT)
    parser.add_argument("--sync-dir", required=True)
    args = parser.parse_args(argv)
    return chain_node_main(args.chain_node.split(","), args.ticks, args.outer_every, Path(args.sync_dir))


if __name__ == "__main__":
    sys.exit(main())
