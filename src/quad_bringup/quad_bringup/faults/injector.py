"""``quad faults inject`` and ``quad faults burst``: bad messages, floods and parameter bursts published into
a running graph, as an insider (its partition) or an outsider (its domain only)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from quad_bringup.faults.base import DISCOVERY_TIMEOUT_S, INJECTED_FRAME
from quad_recording.run_files import read_json


def _corruptions():
    """(topic, field description, function that makes a message of that topic implausible) per injection."""
    from quad_common import messages
    from quad_common.frames import OdometryFields, ReferenceSample, Wrench
    from quad_common.topics import (
        ACCEL_XY,
        ACCEL_Z,
        DISTURBANCE_ESTIMATE,
        ODOM,
        ODOM_OUTER,
        REFERENCE,
        WRENCH,
    )

    nan, inf = float("nan"), float("inf")
    level = OdometryFields((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def odom(ns, **change):
        fields = level._replace(**change)
        msg = messages.odometry_msg(fields, ns)
        msg.header.frame_id = INJECTED_FRAME
        return msg

    def reference(ns, value):
        sample = ReferenceSample(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, value, 0.0, 0.0, 0.0)
        msg = messages.reference_msg([sample] * 5, ns, 2_000_000)
        msg.header.frame_id = INJECTED_FRAME
        return msg

    def accel(ns, x, y, z):
        msg = messages.accel_msg(ns, x, y, z)
        msg.header.frame_id = INJECTED_FRAME
        return msg

    def empty_reference(ns):
        msg = reference(ns, 0.0)
        msg.points = []
        return msg

    def truncated_wrench(ns):
        """Bytes no decoder accepts (the stamp is intact, so the nodes know which tick it claims)."""
        from rclpy.serialization import serialize_message

        return serialize_message(messages.wrench_msg(ns, Wrench(1.0, 0.0, 0.0, 0.0), INJECTED_FRAME))[:40]

    return [
        (ODOM, "pose.position.x = NaN", lambda ns: odom(ns, position=(nan, 0.0, 0.0))),
        (ODOM, "orientation norm 2", lambda ns: odom(ns, orientation=(0.0, 0.0, 0.0, 2.0))),
        (ODOM_OUTER, "twist.angular.z = inf", lambda ns: odom(ns, angular_body=(0.0, 0.0, inf))),
        (REFERENCE, "acceleration x = 1e12", lambda ns: reference(ns, 1e12)),
        (REFERENCE, "no points", empty_reference),
        (ACCEL_Z, "Vz = NaN", lambda ns: accel(ns, 0.0, 0.0, nan)),
        (ACCEL_XY, "Vx = -inf", lambda ns: accel(ns, -inf, 0.0, 0.0)),
        (DISTURBANCE_ESTIMATE, "estimate = 1e9",
         lambda ns: messages.vector3_msg(ns, INJECTED_FRAME, 1e9, 0.0, 0.0)),
        (WRENCH, "force.z = NaN", lambda ns: messages.wrench_msg(ns, Wrench(nan, 0.0, 0.0, 0.0), INJECTED_FRAME)),
        (WRENCH, "torque.x = 1e9", lambda ns: messages.wrench_msg(ns, Wrench(1.0, 1e9, 0.0, 0.0), INJECTED_FRAME)),
        (WRENCH, "truncated CDR (40 bytes)", truncated_wrench),
    ]


def expected_rejections() -> int:
    """Rejections one injection causes: each corrupted message, once per node subscribed to its topic."""
    return sum(sum(1 for node in topic.subscribers if node != "recorder") for topic, _, _ in _corruptions())


def _floods():
    """Flood kind -> (topic, function (stamp_ns, rng) -> message)."""
    from quad_common import messages
    from quad_common.frames import OdometryFields, Wrench
    from quad_common.topics import ODOM, WRENCH

    plausible = OdometryFields((0.3, -0.2, 1.0), (0.0, 0.0, 0.0, 1.0), (0.5, 0.0, 0.0), (0.0, 0.0, 0.0))
    nan = float("nan")
    return {
        # Plausible commands that would fly the vehicle sideways: hover thrust and a roll torque.
        "wrench": (WRENCH, lambda ns, rng: messages.wrench_msg(ns, Wrench(4.77, 0.05, 0.0, 0.0), INJECTED_FRAME)),
        "odom-nan": (ODOM, lambda ns, rng: messages.odometry_msg(plausible._replace(position=(nan, 0.0, 0.0)), ns)),
        "odom-future": (ODOM, lambda ns, rng: messages.odometry_msg(plausible,
                                                                    ns + rng.randrange(1, 4000) * 2_000_000)),
        # A NaN command for the tick the graph is at (the injector answers each state it hears).
        "wrench-nan-now": (WRENCH, lambda ns, rng: messages.wrench_msg(ns, Wrench(nan, 0.0, 0.0, 0.0),
                                                                       INJECTED_FRAME)),
    }


def _timing_of(run_dir: Path):
    from quad_common.params import read_parameter_file
    from quad_common.shared_params import timing_from_params

    return timing_from_params(read_parameter_file(Path(run_dir) / "params.yaml")["plant"])


def inject(run_dir: str | Path, ticks_ahead: int = 40, spacing: int = 7, outsider: bool = False,
           flood: str | None = None, seconds: float = 2.0, rate_hz: float = 1000.0, say=lambda text: None) -> dict:
    """Publish into the run's graph. An insider (default) joins the run's partition, as a faulty node
    would; an ``outsider`` joins only its domain, as any other program could.

    Without ``flood``: each corruption once, stamped ``ticks_ahead + i * spacing`` ticks past the current
    simulation time (so it meets the graph's own message of that tick), once its publisher has matched
    every subscriber the topic table names. With ``flood``: that kind of message at ``rate_hz`` for
    ``seconds`` (an outsider never matches anyone, so it waits only until it sees the graph's writers),
    or, for ``wrench-nan-now``, one answer to every state it hears. Returns {topic: messages sent}."""
    import rclpy

    from quad_bringup.dds import graph_environment
    from quad_bringup.param_tool import ToolError, join_run_domain
    from quad_common.message_types import messages_type
    from quad_common.messages import stamp_ns
    from quad_common.topics import CLOCK, to_rclpy_qos

    join_run_domain(str(run_dir))
    if outsider:  # the run's domain and transports, not its partition
        info = read_json(Path(run_dir) / "run.json") or {}
        os.environ.update(graph_environment(info["domain_id"], info.get("network", False)))
    timing = _timing_of(run_dir)
    floods = _floods()
    if flood is not None and flood not in floods:
        raise ToolError(f"unknown flood {flood!r} (known: {', '.join(floods)})")
    items = [(floods[flood][0], flood, floods[flood][1])] if flood else _corruptions()
    rclpy.init(args=[])  # not our command line (rcl would read it as ROS arguments)
    node = rclpy.create_node("fault_injector")
    try:
        now_ns = []
        node.create_subscription(messages_type(CLOCK), CLOCK.name, lambda m: now_ns.append(stamp_ns(m.clock)),
                                 to_rclpy_qos(CLOCK.qos))
        publishers = {}
        for topic, _, _ in items:
            if topic.name not in publishers:
                publishers[topic.name] = (topic, node.create_publisher(messages_type(topic), topic.name,
                                                                       to_rclpy_qos(topic.qos)))
        _wait_for_the_graph(node, publishers, outsider)
        if flood == "wrench-nan-now":
            return _answer_every_state(node, items[0], publishers, seconds, say)
        say("connected")
        if not outsider:
            _wait_for_clock_and_subscribers(node, publishers, now_ns)
        if flood:
            return _flood(items[0], publishers, timing, now_ns, seconds, rate_hz)
        return _corrupt_once(items, publishers, timing, now_ns, ticks_ahead, spacing)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _matched(publishers: dict, but: tuple[str, ...] = ()) -> bool:
    """Has every publisher matched every subscriber the topic table names (but those in ``but``)?"""
    return all(pub.get_subscription_count() >= len(set(topic.subscribers) - set(but))
               for topic, pub in publishers.values())


def _wait_for_the_graph(node, publishers: dict, outsider: bool) -> None:
    """Until the graph shows up: an insider's publishers matched by every subscriber but the plant's (the
    fault suite holds the plant stopped while a tool connects); an outsider, which cannot hear /clock or
    match anyone, sees the graph's writers."""
    import rclpy

    deadline = time.monotonic() + DISCOVERY_TIMEOUT_S
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if outsider:
            if all(node.get_publishers_info_by_topic(name) for name in publishers):
                return
            continue
        if _matched(publishers, but=("plant",)):
            return
    short = [f"{topic.name} ({pub.get_subscription_count()}/{len(topic.subscribers)})"
             for topic, pub in publishers.values() if pub.get_subscription_count() < len(topic.subscribers)]
    raise TimeoutError(f"the graph did not show up within {DISCOVERY_TIMEOUT_S} s (subscribers short: "
                       f"{', '.join(short) or 'none'})")


def _answer_every_state(node, item, publishers: dict, seconds: float, say) -> dict:
    """``wrench-nan-now``: answer every state stamped k with a command stamped k, for ``seconds`` from the
    first answer."""
    import rclpy

    from quad_common.message_types import messages_type
    from quad_common.messages import stamp_ns
    from quad_common.topics import ODOM, to_rclpy_qos

    topic, _, make = item
    pub = publishers[topic.name][1]
    sent: dict[str, int] = {}

    def answer(msg):
        if not sent:
            say("answering")
        pub.publish(make(stamp_ns(msg.header.stamp), None))
        sent[topic.name] = sent.get(topic.name, 0) + 1

    say("connected")
    # Only once every subscriber of the command has matched, the plant's too (it was held stopped while
    # this tool connected, so it matches only now): an answer the plant does not get leaves it waiting
    # for a command that never comes, the attitude node stopped (measured: 34 answers reached the
    # observer only, and the run ended node_lost after the 20 s deadline).
    deadline = time.monotonic() + DISCOVERY_TIMEOUT_S
    while not _matched({topic.name: (topic, pub)}) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.create_subscription(messages_type(ODOM), ODOM.name, answer, to_rclpy_qos(ODOM.qos))
    while not sent and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + seconds
    while sent and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not sent:
        raise TimeoutError(f"no state to answer within {DISCOVERY_TIMEOUT_S} s")
    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
    return sent


def _wait_for_clock_and_subscribers(node, publishers: dict, now_ns: list) -> None:
    """The current simulation time (the next /clock) and every subscriber, the plant's too."""
    import rclpy

    now_ns.clear()
    deadline = time.monotonic() + DISCOVERY_TIMEOUT_S
    while time.monotonic() < deadline and not (now_ns and _matched(publishers)):
        rclpy.spin_once(node, timeout_sec=0.05)
    if not now_ns:
        raise TimeoutError(f"no /clock within {DISCOVERY_TIMEOUT_S} s")


def _flood(item, publishers: dict, timing, now_ns: list, seconds: float, rate_hz: float) -> dict:
    """``rate_hz`` messages a second for ``seconds``, each stamped for the tick after the one due now."""
    import random

    topic, _, make = item
    rng, period = random.Random(1), 1.0 / rate_hz
    base = timing.tick_of_ns(now_ns[-1]) if now_ns else 0
    sent: dict[str, int] = {}
    start = time.monotonic()
    i = 0
    while time.monotonic() - start < seconds:
        tick = base + int((time.monotonic() - start) * timing.inner_rate_hz)
        publishers[topic.name][1].publish(make(timing.tick_time_ns(tick + 1), rng))
        sent[topic.name] = sent.get(topic.name, 0) + 1
        i += 1
        time.sleep(max(0.0, start + i * period - time.monotonic()))
    return sent


def _corrupt_once(items, publishers: dict, timing, now_ns: list, ticks_ahead: int, spacing: int) -> dict:
    """Each corruption once, ``ticks_ahead + i * spacing`` ticks past the current simulation time; then
    until every subscriber acknowledged them."""
    import rclpy

    sent: dict[str, int] = {}
    first = timing.tick_of_ns(now_ns[-1]) + ticks_ahead
    for i, (topic, _, make) in enumerate(items):
        tick = first + i * spacing
        if topic.rate == "outer":
            tick -= tick % timing.outer_every  # outer topics are stamped at outer ticks
        publishers[topic.name][1].publish(make(timing.tick_time_ns(tick)))
        sent[topic.name] = sent.get(topic.name, 0) + 1
    for _, pub in publishers.values():
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
    return sent


def burst(run_dir: str | Path, calls: int, say=lambda text: None, wait=lambda: None) -> dict:
    """``calls`` parameter requests (list, get of every parameter, describe) spread over the controllers of
    the run, each sent when the previous one is answered; how many were answered within 10 s each."""
    import rclpy
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import qos_profile_parameters

    from quad_bringup.param_tool import join_run_domain

    join_run_domain(str(run_dir))
    rclpy.init(args=[])  # not our command line (rcl would read it as ROS arguments)
    node = rclpy.create_node("quad_param_burst")
    answered = unanswered = misses_in_row = 0
    try:
        clients = [AsyncParameterClient(node, name, qos_profile=qos_profile_parameters) for name in
                   ("attitude_controller", "altitude_controller", "position_controller")]
        for client in clients:
            if not client.wait_for_services(timeout_sec=DISCOVERY_TIMEOUT_S):
                raise TimeoutError(f"no parameter services of {client.remote_node_name}")
        say("connected")
        wait()  # until told to go (the fault suite resumes the plant first)
        names: dict[str, list[str]] = {}
        for i in range(calls):
            if misses_in_row >= 3:
                break  # nobody answers any more (the run ended): no point waiting 10 s for each of the rest
            client = clients[i % len(clients)]
            known = names.get(client.remote_node_name)
            kind = i // len(clients) % 3
            future = (client.list_parameters() if known is None or kind == 0 else
                      client.get_parameters(known) if kind == 1 else client.describe_parameters(known))
            rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
            if not future.done():
                unanswered += 1
                misses_in_row += 1
                continue
            answered += 1
            misses_in_row = 0
            if known is None:
                names[client.remote_node_name] = list(future.result().result.names)
        return {"answered": answered, "unanswered": unanswered}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
