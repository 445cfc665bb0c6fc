"""How much a burst of parameter-service calls delays a node's ticks: the services on the tick's executor
(rclpy's default) against quad_common.param_services (a thread of their own).

    .venv/bin/python scripts/bench_param_services.py [--pairs 4] [--calls 300]

A node with the attitude controller's parameters (declared from its schema, with their descriptors) ticks
on a 2 ms steady timer under an EventsExecutor, as the graph's nodes do, doing 0.3 ms of work per tick.
A client in another process sends ``--calls`` requests (list, get of every parameter, describe of every
parameter, in turn) all at once, as many ``quad param`` commands arriving together would. Printed per
run, over the ticks while the burst lasted: the longest interval between two ticks, the intervals over
50 ms (the plant's real-time deadline) and over 10 ms, the mean; and how long the burst took. The two
variants alternate, ``--pairs`` times, in one session (the machine is shared: compare within a pair).
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

NODE = "bench_attitude_controller"


def serve(variant: str, seconds: float) -> None:
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from quad_attitude_ctrl.params import ATTITUDE_SCHEMA
    from quad_bringup.graph_config import load_run_config
    from quad_common.node_params import _descriptor
    from quad_common.param_services import ParameterServer
    from quad_common.shared_params import SHARED_SCHEMA

    rclpy.init(args=[])
    node = Node(NODE, start_parameter_services=(variant == "executor"))
    values = load_run_config("paper").node("attitude_controller")
    for p in (SHARED_SCHEMA + ATTITUDE_SCHEMA).params:
        value = values[p.name]
        if isinstance(value, list) and not value:
            continue
        node.declare_parameter(p.name, value, _descriptor(p))
    server = None
    if variant == "thread":
        server = ParameterServer()
        server.serve(node)
    ticks: list[int] = []

    def tick():
        ticks.append(time.monotonic_ns())
        end = time.perf_counter() + 0.0003  # the work of a tick
        while time.perf_counter() < end:
            pass

    node.create_timer(0.002, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    executor = EventsExecutor()
    executor.add_node(node)
    print("ready", flush=True)
    stop = time.monotonic() + seconds
    while time.monotonic() < stop:
        executor.spin_once(timeout_sec=0.1)
    print(" ".join(map(str, ticks)), flush=True)
    if server is not None:
        server.stop()
    node.destroy_node()
    rclpy.try_shutdown()


def burst(calls: int) -> None:
    """All ``calls`` requests at once (as many quad param commands arriving together would), then every
    answer."""
    import rclpy
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import qos_profile_parameters

    rclpy.init(args=[])
    node = rclpy.create_node("bench_burst")
    client = AsyncParameterClient(node, NODE, qos_profile=qos_profile_parameters)
    client.wait_for_services(timeout_sec=60.0)
    first = client.list_parameters()
    rclpy.spin_until_future_complete(node, first, timeout_sec=10.0)
    names = list(first.result().result.names)
    start = time.monotonic_ns()
    futures = [client.list_parameters() if i % 3 == 0 else client.get_parameters(names) if i % 3 == 1
               else client.describe_parameters(names) for i in range(calls)]
    deadline = time.monotonic() + 60.0
    while not all(f.done() for f in futures) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(start, time.monotonic_ns(), sum(f.done() for f in futures), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def one(variant: str, calls: int, seconds: float) -> str:
    env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", "231"))
    server = subprocess.Popen([sys.executable, __file__, "--serve", variant, "--seconds", str(seconds)],
                              stdout=subprocess.PIPE, text=True, env=env)
    server.stdout.readline()  # ready
    client = subprocess.run([sys.executable, __file__, "--burst", str(calls)], capture_output=True, text=True,
                            env=env, timeout=300)
    out, _ = server.communicate(timeout=300)
    start, end, answered = map(int, client.stdout.split())
    ticks = [int(t) for t in out.split() if start <= int(t) <= end]
    gaps = [(b - a) * 1e-6 for a, b in zip(ticks, ticks[1:])]
    return (f"{variant:8s} during the burst ({(end - start) * 1e-9:.2f} s, {answered} of {calls} calls answered): "
            f"{len(ticks)} ticks, "
            f"longest interval {max(gaps):6.1f} ms, mean {sum(gaps) / len(gaps):5.2f} ms, over 50 ms: "
            f"{sum(g > 50 for g in gaps):3d}, over 10 ms: {sum(g > 10 for g in gaps):4d}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=4)
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--serve", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--burst", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args.serve, args.seconds)
        return
    if args.burst:
        burst(args.burst)
        return
    from quad_bringup.dds import allocate_domain_id, graph_environment

    with allocate_domain_id(purpose="bench_param_services") as lease:
        os.environ.update(graph_environment(int(lease)))
        print(f"load average {os.getloadavg()[0]:.1f}; domain {int(lease)}")
        for _ in range(args.pairs):
            for variant in ("executor", "thread"):
                print(one(variant, args.calls, seconds=20.0), flush=True)
        print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
