"""The shipped Foxglove layout (``src/quad_viz/layouts/quad.json``), generated here so that every message path
it plots can be checked against the message types (test_layout.py):

    .venv/bin/python -m quad_viz.layout        # rewrites layouts/quad.json

The file is in the format the Foxglove app exports and imports ("Layouts > Import from file..."):
``configById`` (panel id ``Type!name`` -> its settings), ``layout`` (a tree of splits, ``first``/``second``
with ``direction`` and ``splitPercentage``), ``globalVariables``, ``userNodes``, ``playbackConfig``.

Panels: the 3D scene (/quad/scene, following base_link from /quad/transform); plots of x, y, z against their
references, psi against psi_d, the four rotor speeds, the observer's estimate against the true disturbance;
the /diagnostics summary and detail. Plots use the messages' log time ("receiveTime"), which in a bag and on
the live bridge alike is the message's stamp (simulation time).
"""

from __future__ import annotations

import json
from pathlib import Path

from quad_common.topics import (
    BODY_FRAME,
    BY_NAME,
    DIAGNOSTICS,
    DISTURBANCE,
    DISTURBANCE_ESTIMATE,
    ODOM_OUTER,
    REFERENCE,
    ROTOR_SPEEDS,
    SCENE,
    SCENE_TRANSFORM,
)

LAYOUT_FILE = Path(__file__).resolve().parent.parent / "layouts" / "quad.json"


_REF = f"{REFERENCE.name}.points[0].transforms[0]"


def _series(value: str, label: str, color: str | None = None) -> dict:
    series = {"value": value, "enabled": True, "timestampMethod": "receiveTime", "label": label}
    if color is not None:
        series["color"] = color
    return series


def _plot(title: str, series: list[dict]) -> dict:
    return {"paths": series, "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True,
            "legendDisplay": "floating", "isSynced": True, "xAxisVal": "timestamp", "sidebarDimension": 240,
            "foxglovePanelTitle": title}


def _split(first, second, direction: str, percent: float) -> dict:
    return {"first": first, "second": second, "direction": direction, "splitPercentage": percent}


def _column(ids: list[str]):
    """Panels one above the other, evenly."""
    if len(ids) == 1:
        return ids[0]
    return _split(ids[0], _column(ids[1:]), "column", 100.0 / len(ids))


def layout() -> dict:
    measured, desired = "#1f77b4", "#2ca02c"
    axes = [("x", "x"), ("y", "y"), ("z", "z")]
    plots = {
        f"Plot!{axis}": _plot(f"{axis} and {axis}_d [m]", [
            _series(f"{ODOM_OUTER.name}.pose.pose.position.{field}", axis, measured),
            _series(f"{_REF}.translation.{field}", f"{axis}_d", desired)])
        for axis, field in axes
    }
    # psi_d from the reference's yaw quaternion, not /quad/attitude_setpoint.vector.z (the same value): a
    # live client then needs no 500 Hz topic for it (each such topic costs the live bridge a reader).
    plots["Plot!psi"] = _plot("psi and psi_d [rad]", [
        _series(f"{ODOM_OUTER.name}.pose.pose.orientation.@rpy.yaw", "psi", measured),
        _series(f"{_REF}.rotation.@rpy.yaw", "psi_d", desired)])
    plots["Plot!rotors"] = _plot("rotor speeds [rad/s]", [
        _series(f"{ROTOR_SPEEDS.name}.velocity[{i}]", f"rotor_{i + 1}") for i in range(4)])
    plots["Plot!observer"] = _plot("observer: estimate and true D [rad/s^2]", [
        s for name, field in (("phi", "x"), ("theta", "y"), ("psi", "z"))
        for s in (_series(f"{DISTURBANCE_ESTIMATE.name}.vector.{field}", f"D_{name} estimate"),
                  _series(f"{DISTURBANCE.name}.wrench.torque.{field}", f"D_{name} true"))])
    three_d = {
        "cameraState": {"distance": 4.0, "perspective": True, "phi": 60.0, "thetaOffset": 45.0,
                        "targetOffset": [0.0, 0.0, 0.0], "target": [0.0, 0.0, 0.0],
                        "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01, "far": 5000.0},
        "followMode": "follow-position",
        "followTf": BODY_FRAME,
        "scene": {},
        "transforms": {},
        "topics": {SCENE.name: {"visible": True}, SCENE_TRANSFORM.name: {"visible": True}},
        "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid", "frameId": "world", "size": 10,
                            "divisions": 20, "lineWidth": 1, "color": "#248eff80", "position": [0, 0, 0],
                            "rotation": [0, 0, 0], "order": 1}},
        "publish": {"type": "point", "poseTopic": "/move_base_simple/goal", "pointTopic": "/clicked_point",
                    "poseEstimateTopic": "/initialpose", "poseEstimateXDeviation": 0.5,
                    "poseEstimateYDeviation": 0.5, "poseEstimateThetaDeviation": 0.26179939},
        "imageMode": {},
        "foxglovePanelTitle": "3D scene",
    }
    config = {
        "3D!scene": three_d,
        **plots,
        "DiagnosticSummary!diagnostics": {"topicToRender": DIAGNOSTICS.name, "minLevel": 0, "pinnedIds": [],
                                          "hardwareIdFilter": "", "sortByLevel": True},
        "DiagnosticStatusPanel!diagnostics": {"topicToRender": DIAGNOSTICS.name, "collapsedSections": [],
                                              "selectedHardwareId": "quad_sim", "splitFraction": 0.5},
    }
    left = _split("3D!scene", _split("DiagnosticSummary!diagnostics", "DiagnosticStatusPanel!diagnostics", "row",
                                     50.0), "column", 65.0)
    right = _split(_column(["Plot!x", "Plot!y", "Plot!z"]),
                   _column(["Plot!psi", "Plot!rotors", "Plot!observer"]), "row", 50.0)
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
            "layout": _split(left, right, "row", 45.0)}


def topic_types() -> dict[str, str]:
    """Every topic the layout names, with its type (quad_common.topics)."""
    names = set()
    for panel in layout()["configById"].values():
        for series in panel.get("paths", []):
            names.add(series["value"].split(".", 1)[0])
        names.update(panel.get("topics", {}))
        if "topicToRender" in panel:
            names.add(panel["topicToRender"])
    return {n: BY_NAME[n].type_name for n in sorted(names)}


def text() -> str:
    return json.dumps(layout(), indent=2) + "\n"


if __name__ == "__main__":
    LAYOUT_FILE.write_text(text())
    print(f"wrote {LAYOUT_FILE}")
