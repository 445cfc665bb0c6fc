"""Parameters of the scene node (SCENE_SCHEMA, config/scene.yaml) and of the live bridge (LIVE_SCHEMA)."""

from __future__ import annotations

from quad_common.params import Param, ParamSchema
from quad_viz.scene import SceneConfig

SCENE_SCHEMA = ParamSchema(
    (
        Param("rate_hz", float, "scene frames per second of simulation time (drawn on outer ticks, so at most "
              "timing.outer_rate_hz)", low=0.0, low_open=True),
        Param("trail_s", float, "length of the vehicle's trail [s]", low=0.0),
        Param("behind_s", float, "length of the reference path drawn behind the reference point [s]", low=0.0),
        Param("ahead_s", float, "length of the reference path drawn ahead of the reference point [s]", low=0.0),
        Param("ahead_step_s", float, "sample spacing of the reference path ahead [s]", low=0.0, low_open=True),
        Param("history_step_s", float, "spacing of the points kept for the trail and the reference path behind [s]",
              low=0.0, low_open=True),
        Param("thrust_arrow_m", float, "length of the commanded-thrust arrow at hover thrust m g [m]", low=0.0,
              low_open=True),
    ),
)

LIVE_SCHEMA = ParamSchema(
    (
        Param("address", str, "address the WebSocket server binds to (127.0.0.1: this machine only)"),
        Param("port", int, "TCP port of the WebSocket server (0: any free port)", low=0, high=65535),
        Param("rate_hz", float, "messages forwarded per topic and second of simulation time (event topics such "
              "as /diagnostics: all)", low=0.0, low_open=True),
        Param("hold", bool, "create no DDS subscription until released (SIGUSR1, or the container once the "
              "plant has started), so the bridge never counts in the graph's start-up handshake"),
    ),
)

def scene_config_from_params(values, model) -> SceneConfig:
    """The scene's geometry and lengths from validated SCENE_SCHEMA values and the nominal model."""
    return SceneConfig(arm_length=model.arm_length, mass=model.mass, gravity=model.gravity,
                       trail_s=values["trail_s"], behind_s=values["behind_s"], ahead_s=values["ahead_s"],
                       history_step_s=values["history_step_s"], thrust_arrow_m=values["thrust_arrow_m"])
