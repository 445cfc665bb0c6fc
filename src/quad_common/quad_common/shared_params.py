"""Parameters every node shares: the nominal vehicle model and the cascade timing.

They live in the ``/**`` section of ``config/common.yaml`` so one value serves every node (ROS applies
``/**`` to all nodes). The plant scales the nominal model by its own ``uncertainty.*`` factors.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from quad_common.model import DRAG_FORMS, QuadrotorParams
from quad_common.params import Param, ParamSchema, divides

_MODEL_DOC = {
    "mass": "vehicle mass m [kg]",
    "gravity": "gravitational acceleration g [m/s^2]",
    "arm_length": "arm length l [m]",
    "inertia_x": "moment of inertia Ix [kg m^2]",
    "inertia_y": "moment of inertia Iy [kg m^2]",
    "inertia_z": "moment of inertia Iz [kg m^2]",
    "rotor_inertia": "rotor inertia Jr [kg m^2]",
    "thrust_factor": "rotor thrust factor Kp [N s^2]",
    "drag_torque_factor": "rotor drag-torque factor Cd [N m s^2]",
    "drag_x": "translational drag K_ax [N s/m]",
    "drag_y": "translational drag K_ay [N s/m]",
    "drag_z": "translational drag K_az [N s/m]",
    "drag_roll": "rotational drag K_aphi [N m s^2]",
    "drag_pitch": "rotational drag K_atheta [N m s^2]",
    "drag_yaw": "rotational drag K_apsi [N m s^2]",
    "rotor_speed_max": "rotor speed limit w_max [rad/s]: each w_i is limited to [0, w_max] (the plant clips; "
                       "the attitude controller's allocation keeps its command within it)",
}
_NONNEGATIVE = {"drag_x", "drag_y", "drag_z", "drag_roll", "drag_pitch", "drag_yaw", "rotor_inertia"}

MODEL_SCHEMA = ParamSchema(
    tuple(
        Param(f"model.{name}", float, doc, low=0.0, low_open=name not in _NONNEGATIVE)
        for name, doc in _MODEL_DOC.items()
    )
    + (Param("model.drag_form", str, "quadratic rotational drag: 'signed' (w|w|) or 'printed' (w^2)",
             choices=DRAG_FORMS),)
)

TIMING_SCHEMA = ParamSchema(
    (
        Param("timing.inner_rate_hz", float, "inner loop (observer, attitude) and plant tick rate [Hz]",
              low=1.0, high=100000.0),
        Param("timing.outer_rate_hz", float, "outer loop (reference, altitude, position) rate [Hz]",
              low=0.1, high=100000.0),
    ),
    (divides("timing.outer_rate_hz", "timing.inner_rate_hz"),),
)

GRAPH_MODES = ("lockstep", "realtime")
#: A lockstep node idle this fraction of graph.input_timeout_s reports ``waiting`` on /diagnostics (1 s of
#: the default 5 s); the plant's failsafe deadline must be longer (quad_plant.params).
STALL_REPORT_FRACTION = 0.2
GRAPH_NODE_NAMES = ("plant", "reference", "altitude_controller", "position_controller", "disturbance_observer",
                    "attitude_controller", "scene", "recorder")

GRAPH_SCHEMA = ParamSchema(
    (
        Param("graph.mode", str, "lockstep: the plant waits for each tick's command; realtime: wall-clock "
              "paced, nobody waits", choices=GRAPH_MODES),
        Param("graph.nodes", list, "the nodes of this run (sets whom each publisher waits for at start-up)",
              item=str),
        Param("graph.layout", str, "which nodes share an OS process: per-node, composed, loops, vehicle, or a "
              "YAML file of groups (quad_bringup.layouts)"),
        Param("graph.priority", int, "SCHED_FIFO priority of every process of the run once the plant ticks "
              "(root or CAP_SYS_NICE), for real time on a loaded machine; 0 = the normal scheduler", low=0, high=99),
        Param("graph.startup_timeout_s", float, "wall-clock limit for the graph to connect [s]", low=0.0,
              low_open=True),
        Param("graph.input_timeout_s", float, "wall-clock limit for a tick's inputs once running [s]", low=0.0,
              low_open=True),
        Param("graph.summary_dir", str, "directory for each node's exit summary (message counts); '' = none"),
        Param("graph.rejection_limit", int, "ticks in a row on which an input had only rejected messages (or a "
              "law only non-finite outputs) before the node declares it lost and the plant runs its failsafe",
              low=1, high=100000),
        Param("graph.realtime_input_deadline_s", float, "real-time mode: an input without a new message for this "
              "much simulation time, while the node's own trigger keeps arriving, is lost (a dead outer loop) [s]",
              low=0.0, low_open=True),
        Param("graph.realtime_catch_up", bool, "real time: a plant behind the wall clock runs the due ticks back to "
              "back (the vehicle's world does not wait); false: it skips them and simulated time falls behind"),
        Param("graph.deadline_miss_s", float, "a plant tick that runs later than this after its real-time due "
              "time (lockstep: whose round trip exceeds one period by this) is a deadline miss [s]", low=0.0),
        Param("graph.tracking.settle_s", float, "settling window of the metrics and the tracking verdict: errors "
              "count from this time on [s]", low=0.0),
        Param("graph.tracking.max_position_error_m", list, "tracking verdict: a run that ends with |x - x_d|, "
              "|y - y_d| or |z - z_d| beyond these after the settling window ends tracking_lost [m]",
              low=0.0, low_open=True, length=3),
        Param("graph.tracking.max_attitude_error_rad", list, "tracking verdict: the same for phi, theta (against "
              "the filtered desired angles) and psi [rad]", low=0.0, low_open=True, length=3),
    ),
    (lambda v: next(((("graph.nodes", f"unknown node {n!r} (known: {', '.join(GRAPH_NODE_NAMES)})"))
                     for n in v["graph.nodes"] if n not in GRAPH_NODE_NAMES), None),
     lambda v: None if "timing.outer_rate_hz" not in v or
     v["graph.realtime_input_deadline_s"] > 2.0 / v["timing.outer_rate_hz"] else
     ("graph.realtime_input_deadline_s", f"must exceed two outer periods (2 / timing.outer_rate_hz = "
      f"{2.0 / v['timing.outer_rate_hz']:g} s): outer inputs arrive once per period, got "
      f"{v['graph.realtime_input_deadline_s']!r}")),
)

SHARED_SCHEMA = MODEL_SCHEMA + TIMING_SCHEMA + GRAPH_SCHEMA


def model_from_params(values) -> QuadrotorParams:
    return QuadrotorParams(**{f.name: values[f"model.{f.name}"] for f in fields(QuadrotorParams)})


@dataclass(frozen=True)
class Timing:
    """Cascade timing (Fig. 2): the plant ticks at ``inner_rate_hz``; the outer loop every
    ``outer_every`` ticks."""

    inner_rate_hz: float
    outer_rate_hz: float

    @property
    def dt(self) -> float:
        return 1.0 / self.inner_rate_hz

    @property
    def outer_every(self) -> int:
        return int(round(self.inner_rate_hz / self.outer_rate_hz))

    def is_outer_tick(self, tick: int) -> bool:
        return tick % self.outer_every == 0

    def tick_time(self, tick: int) -> float:
        """Simulation time of a tick, computed from the integer tick to avoid accumulated round-off."""
        return tick / self.inner_rate_hz

    def tick_time_ns(self, tick: int) -> int:
        return int(round(tick * 1e9 / self.inner_rate_hz))

    def tick_of_ns(self, ns: int) -> int:
        """The tick a message stamp belongs to (inverse of :meth:`tick_time_ns`)."""
        return int(round(ns * self.inner_rate_hz * 1e-9))


def timing_from_params(values) -> Timing:
    return Timing(values["timing.inner_rate_hz"], values["timing.outer_rate_hz"])
