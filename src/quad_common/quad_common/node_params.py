"""ROS parameters of a node from its schema (quad_common.params): each declared typed and described, with
its range as checked, read-only while running unless the node says otherwise, and validated."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from quad_common.params import ParameterError, ParamSchema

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
