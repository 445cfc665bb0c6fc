"""The shipped Foxglove layout: the file is the generator's output, its panel tree is whole, and every
message path it plots names a numeric field of its topic's type."""

from __future__ import annotations

import json
import re

import pytest

from quad_common.schemas import typestore
from quad_viz import layout

_STEP = re.compile(r"^(\w+)(?:\[(\d+)\])?$")
_NUMERIC = {"float64", "float32", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64"}


def resolve(store, type_name: str, path: str) -> str:
    """The ROS base type a message path (``pose.pose.position.x``, ``points[0].transforms[0].rotation.@rpy.yaw``,
    ``velocity[2]``) ends in, from the type's definition; raises AssertionError naming the broken step."""
    kind = ("name", type_name)
    steps = path.split(".")
    for i, step in enumerate(steps):
        if step == "@rpy":  # FoxQL's quaternion -> roll, pitch, yaw (radians)
            assert kind == ("name", "geometry_msgs/msg/Quaternion"), f"{path}: @rpy of {kind}"
            assert steps[i + 1:] in (["roll"], ["pitch"], ["yaw"]), path
            return "float64"
        match = _STEP.match(step)
        assert match and kind[0] == "name", f"{path}: {step!r} inside {kind}"
        fields = dict(store.fielddefs[kind[1]][1])
        assert match.group(1) in fields, f"{path}: {kind[1]} has no field {match.group(1)!r}"
        nodetype, detail = fields[match.group(1)]
        if match.group(2) is not None:
            assert nodetype.name in ("ARRAY", "SEQUENCE"), f"{path}: {step} indexes a non-array"
            nodetype, detail = detail[0]
        kind = ("name", detail) if nodetype.name == "NAME" else ("base", detail[0])
    assert kind[0] == "base", f"{path} ends in a message ({kind[1]}), not a number"
    return kind[1]


def test_the_shipped_file_is_the_generated_layout():
    assert json.loads(layout.LAYOUT_FILE.read_text()) == layout.layout(), \
        "regenerate it: .venv/bin/python -m quad_viz.layout"


def test_the_panel_tree_and_the_panels_agree():
    data = layout.layout()

    def leaves(node):
        if isinstance(node, str):
            return [node]
        assert set(node) == {"first", "second", "direction", "splitPercentage"}
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
        return leaves(node["first"]) + leaves(node["second"])

    ids = leaves(data["layout"])
    assert sorted(ids) == sorted(data["configById"]) and len(set(ids)) == len(ids)
    kinds = {i.split("!")[0] for i in ids}
    assert kinds == {"3D", "Plot", "DiagnosticSummary", "DiagnosticStatusPanel"}
    titles = [p["foxglovePanelTitle"] for i, p in data["configById"].items() if i.startswith("Plot!")]
    assert len(titles) == 6  # x, y, z, psi, rotor speeds, observer


def test_every_plotted_path_is_a_number_of_its_topic():
    store = typestore()
    types = layout.topic_types()
    plotted = 0
    for panel in layout.layout()["configById"].values():
        for series in panel.get("paths", []):
            topic, _, path = series["value"].partition(".")
            assert resolve(store, types[topic], path) in _NUMERIC, series["value"]
            plotted += 1
    assert plotted == 2 * 4 + 4 + 6
    assert types["/quad/rotor_speeds"] == "sensor_msgs/msg/JointState"


@pytest.mark.parametrize("path", ["pose.pose.position.w", "pose.pose", "pose.covariance[0].x",
                                  "pose.pose.position.@rpy.yaw"])
def test_resolve_refuses_a_wrong_path(path):
    with pytest.raises(AssertionError):
        resolve(typestore(), "nav_msgs/msg/Odometry", path)
