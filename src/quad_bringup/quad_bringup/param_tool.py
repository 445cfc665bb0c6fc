"""``quad param list|get|set|describe NODE ...``: the parameters of a running node, over the standard
parameter services (there is no ``ros2 param`` on PyPI).

The tool joins the run's DDS domain: ``--run RUN_DIR`` reads it from the run's ``run.json``; without it,
the environment's ROS_DOMAIN_ID is used. A refused ``set`` prints the node's reason and exits 1.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import yaml

from quad_common.errors import QuadError
from quad_common.params import load_yaml, yaml_error_text

TIMEOUT_S = 20.0  # discovery of a node's services took over 10 s on this loaded machine


class ToolError(QuadError):
    pass


def _alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except (OSError, TypeError, ValueError):
        return False
    return True


def join_run_domain(run_dir: str | None) -> None:
    """Put this process in the DDS domain, transport profile and partition of the running graph of
    ``run_dir`` (its run.json), so the rclpy context it creates next sees that graph's nodes. None: stay
    as is. Raises ToolError when the run is not (or no longer) going."""
    from quad_bringup.dds import graph_environment

    if run_dir is None:
        return
    info_path = Path(run_dir) / "run.json"
    try:
        info = json.loads(info_path.read_text())
    except (OSError, ValueError) as err:
        raise ToolError(f"{info_path}: cannot read the run's domain ({err}); is the run still going?") from None
    if not isinstance(info, dict) or not isinstance(info.get("domain_id"), int):
        raise ToolError(f"{info_path} does not say which DDS domain the run uses")
    if info.get("finished"):
        raise ToolError(f"run {run_dir} has finished: its nodes are gone")
    if "launcher_pid" in info and not _alive(info["launcher_pid"]):
        raise ToolError(f"run {run_dir} is not going: its quad run (pid {info['launcher_pid']}) is gone")
    # A run's tool profile (UDP only: quad_bringup.dds.TOOL_PROFILE_NAME says why); a run from before it, its own.
    chosen = info.get("tool_profile") or info.get("profile")
    profile = Path(run_dir) / chosen if chosen else None
    os.environ.update(graph_environment(info["domain_id"], info.get("network", False), profile=profile))


def _value_text(value) -> str:
    from rcl_interfaces.msg import ParameterType

    kinds = {ParameterType.PARAMETER_BOOL: "bool_value", ParameterType.PARAMETER_INTEGER: "integer_value",
             ParameterType.PARAMETER_DOUBLE: "double_value", ParameterType.PARAMETER_STRING: "string_value",
             ParameterType.PARAMETER_DOUBLE_ARRAY: "double_array_value",
             ParameterType.PARAMETER_STRING_ARRAY: "string_array_value",
             ParameterType.PARAMETER_INTEGER_ARRAY: "integer_array_value",
             ParameterType.PARAMETER_BOOL_ARRAY: "bool_array_value",
             # an empty list (rclpy can type one only as bytes: quad_common.node_params._redeclare_empty)
             ParameterType.PARAMETER_BYTE_ARRAY: "byte_array_value"}
    if value.type == ParameterType.PARAMETER_NOT_SET:
        return "(not set)"
    v = getattr(value, kinds[value.type])
    return str(list(v)) if not isinstance(v, (bool, int, float, str)) else str(v)


def _coerce(value, ptype):
    """A YAML-parsed value converted to the declared type where that is lossless (8 -> 8.0)."""
    from rcl_interfaces.msg import ParameterType

    if ptype == ParameterType.PARAMETER_DOUBLE and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if ptype == ParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return value


def run(args) -> int:
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import qos_profile_parameters

    join_run_domain(args.run)
    rclpy.init(args=[])  # not sys.argv: rcl would read a value such as a:=b as a remap rule
    node = rclpy.create_node("quad_param_tool")
    try:
        # The parameter profile (depth 1000), not the services' default (10), for the answers too: a reply that
        # arrives while ten others wait is otherwise dropped, and the request is never answered.
        client = AsyncParameterClient(node, args.node, qos_profile=qos_profile_parameters)
        if not client.wait_for_services(timeout_sec=TIMEOUT_S):
            raise ToolError(f"node {args.node!r} does not answer (no parameter services within {TIMEOUT_S} s)")

        def call(future):
            rclpy.spin_until_future_complete(node, future, timeout_sec=TIMEOUT_S)
            if not future.done():
                raise ToolError(f"node {args.node!r} did not reply within {TIMEOUT_S} s")
            return future.result()

        declared = set(call(client.list_parameters()).result.names)
        if args.action == "list":
            print("\n".join(sorted(declared)))
            return 0
        wanted = args.names if args.action in ("get", "describe") else [args.name]
        unknown = [n for n in wanted if n not in declared]
        if unknown:  # the services answer nothing at all when one name is unknown: say which
            print(f"quad param: node {args.node!r} has no parameter {', '.join(repr(n) for n in unknown)} "
                  f"(quad param list {args.node} shows them all)", file=sys.stderr)
            return 1
        if args.action == "get":
            values = call(client.get_parameters(args.names)).values
            if len(values) != len(args.names):
                raise ToolError(f"node {args.node!r} answered {len(values)} values for {len(args.names)} names")
            for name, value in zip(args.names, values):
                print(f"{name}: {_value_text(value)}")
            return 0 if all(v.type != 0 for v in values) else 1
        if args.action == "describe":
            for d in call(client.describe_parameters(args.names)).descriptors:
                ro = " (read-only while running)" if d.read_only else ""
                print(f"{d.name}: {d.description}{ro}")
            return 0
        # set
        try:
            value = load_yaml(args.value)
        except yaml.YAMLError as err:
            raise ToolError(f"value {args.value!r} is not valid YAML: {yaml_error_text(err)}") from None
        types = call(client.get_parameter_types([args.name])).types
        value = _coerce(value, types[0] if types else 0)
        try:
            parameter = Parameter(args.name, value=value)
        except (TypeError, ValueError) as err:
            raise ToolError(f"value {args.value!r} cannot be a parameter value: {err}") from None
        result = call(client.set_parameters([parameter])).results[0]
        if not result.successful:
            print(f"refused: {result.reason}", file=sys.stderr)
            return 1
        print(f"set {args.node} {args.name} = {value!r} (takes effect at the next tick)")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def add_commands(subparsers) -> None:
    p = subparsers.add_parser("param", help="list, get, set or describe parameters of a running node")
    run_help = "the run directory whose graph to talk to (default: ROS_DOMAIN_ID)"
    p.add_argument("--run", default=None, help=run_help)
    actions = p.add_subparsers(dest="action", required=True)
    parsers = {name: actions.add_parser(name) for name in ("list", "get", "describe", "set")}
    for a in parsers.values():
        a.add_argument("--run", default=argparse.SUPPRESS, help=run_help)  # before or after the action
        a.add_argument("node")
    for name in ("get", "describe"):
        parsers[name].add_argument("names", nargs="+")
    parsers["set"].add_argument("name")
    parsers["set"].add_argument("value", help="parsed as YAML: 2.5, 1e-3, true, [1, 2, 3], bsmc")
    p.set_defaults(handler=_handle)


def _handle(args) -> int:
    try:
        return run(args)
    except ToolError as err:
        print(f"quad param: {err}", file=sys.stderr)
        return 2
