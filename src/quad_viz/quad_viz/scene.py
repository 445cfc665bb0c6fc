"""The 3D scene of a flight, as plain data: what quad_viz.scene_node turns into a
``visualization_msgs/MarkerArray`` and a ``geometry_msgs/TransformStamped`` (no rclpy, no messages here).

A frame is built from decoded values only: the vehicle's position and attitude quaternion (odometry), the
reference position (the reference message), the virtual controls (Vx, Vy, Vz) of the outer loops, and the
reference path ahead (sampled from the reference trajectory, :class:`PathAhead`). It holds

* the transform ``world -> base_link`` (the vehicle's pose);
* the vehicle in ``base_link``: a body plate, two rotor arms and four rotor discs, rotor i at the place the
  corrected mixer of eq (7) puts it (:data:`ROTOR_DIRECTIONS`), the front rotor (2, on +x) in red;
* in ``world``: the trail (the vehicle's positions of the last ``trail_s``), the reference path behind (the
  reference positions of the last ``behind_s``) and ahead (the next ``ahead_s``), the reference point, and the
  commanded thrust as an arrow from the vehicle, ``m (Vx, Vy, Vz + g)`` (eq 9 before the attitude node's Vz
  clip and tilt limit), ``thrust_arrow_m`` long at hover thrust ``m g``.

Frames come at most ``rate_hz`` per second of simulation time (:class:`SimRatePacer`), so the scene costs a
bounded amount of work per second of flight whatever the tick rate.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from quad_common.topics import BODY_FRAME, WORLD_FRAME

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (x, y, z, w)
Rgba = tuple[float, float, float, float]

# visualization_msgs/msg/Marker's type constants (test_scene_node checks them against the message class).
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST = 0, 1, 2, 3, 4, 5

#: Where rotor i sits in base_link, in arm lengths. The corrected mixer (quad_common.model, eq 7) has
#: u2 = Kp (w3^2 - w1^2), u3 = Kp (w4^2 - w2^2), and the wrench carries torque (l u2, l u3, u4). A rotor force
#: f along +z at (x, y) gives the torque (y f, -x f, 0), so roll needs rotors 3 and 1 at y = +l and -l, pitch
#: rotors 4 and 2 at x = -l and +l: a "+" frame with rotor 2 in front.
ROTOR_DIRECTIONS: dict[int, Vec3] = {1: (0.0, -1.0, 0.0), 2: (1.0, 0.0, 0.0), 3: (0.0, 1.0, 0.0), 4: (-1.0, 0.0, 0.0)}
FRONT_ROTOR = 2

IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)
BODY_COLOR: Rgba = (0.25, 0.25, 0.28, 1.0)
ARM_COLOR: Rgba = (0.55, 0.55, 0.58, 1.0)
ROTOR_COLOR: Rgba = (0.8, 0.8, 0.82, 0.8)
FRONT_ROTOR_COLOR: Rgba = (0.9, 0.2, 0.15, 0.8)
TRAIL_COLOR: Rgba = (0.2, 0.45, 0.95, 1.0)
BEHIND_COLOR: Rgba = (0.2, 0.7, 0.3, 0.5)
AHEAD_COLOR: Rgba = (0.2, 0.85, 0.35, 1.0)
REFERENCE_COLOR: Rgba = (0.2, 0.85, 0.35, 1.0)
THRUST_COLOR: Rgba = (1.0, 0.6, 0.1, 1.0)


class SimRatePacer:
    """At most ``rate_hz`` events per second of simulation time: an event is due when its stamp lies in
    another slot of length 1/rate_hz than the last due event's. Keyed on stamps, not on the wall clock, so
    a lockstep run faster or slower than real time gives the same frames; a stamp that goes back (a replay
    starting over) is due at once."""

    def __init__(self, rate_hz: float):
        if not rate_hz > 0.0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
        self.rate_hz = float(rate_hz)
        self._last_slot: int | None = None

    def due(self, stamp_ns: int) -> bool:
        slot = math.floor(stamp_ns * 1e-9 * self.rate_hz + 1e-9)  # + 1e-9: a stamp on a slot edge is in it
        if slot == self._last_slot:
            return False
        self._last_slot = slot
        return True


@dataclass(frozen=True)
class SceneConfig:
    arm_length: float  # l [m]
    mass: float  # m [kg]
    gravity: float  # g [m/s^2]
    trail_s: float = 10.0
    behind_s: float = 5.0
    ahead_s: float = 3.0
    history_step_s: float = 0.1  # spacing of the points kept for the trail and the path behind [s]
    thrust_arrow_m: float = 0.3  # arrow length at hover thrust m g [m]

    @property
    def rotor_radius(self) -> float:
        return 0.4 * self.arm_length

    @property
    def thrust_scale(self) -> float:
        """Arrow metres per newton."""
        return self.thrust_arrow_m / (self.mass * self.gravity)


@dataclass(frozen=True)
class MarkerSpec:
    """One marker: what visualization_msgs/Marker needs, in its field names' order of meaning."""

    namespace: str
    id: int
    kind: int
    frame_id: str
    position: Vec3 = (0.0, 0.0, 0.0)
    orientation: Quat = IDENTITY
    scale: Vec3 = (1.0, 1.0, 1.0)
    color: Rgba = (1.0, 1.0, 1.0, 1.0)
    points: tuple[Vec3, ...] = ()


@dataclass(frozen=True)
class Frame:
    stamp_ns: int
    translation: Vec3  # world -> base_link
    rotation: Quat
    markers: tuple[MarkerSpec, ...]


def commanded_thrust(mass: float, gravity: float, vx: float, vy: float, vz: float) -> Vec3:
    """The thrust vector the outer loops command, in world [N]: m (Vx, Vy, Vz + g), whose norm is u1 of eq 9."""
    return (mass * vx, mass * vy, mass * (vz + gravity))


def vehicle_markers(config: SceneConfig) -> tuple[MarkerSpec, ...]:
    """The vehicle in base_link: body plate, arms (rotor 1-3 and 2-4) and the four rotor discs."""
    l = config.arm_length
    rotor = {i: (d[0] * l, d[1] * l, d[2] * l) for i, d in ROTOR_DIRECTIONS.items()}
    plate = 0.3 * l
    markers = [
        MarkerSpec("body", 0, CUBE, BODY_FRAME, scale=(plate, plate, 0.2 * plate), color=BODY_COLOR),
        MarkerSpec("arms", 0, LINE_LIST, BODY_FRAME, scale=(0.08 * l, 0.0, 0.0), color=ARM_COLOR,
                   points=(rotor[1], rotor[3], rotor[2], rotor[4])),
    ]
    diameter = 2.0 * config.rotor_radius
    for i, place in rotor.items():
        markers.append(MarkerSpec("rotors", i, CYLINDER, BODY_FRAME, position=(place[0], place[1], 0.04 * l),
                                  scale=(diameter, diameter, 0.02 * l),
                                  color=FRONT_ROTOR_COLOR if i == FRONT_ROTOR else ROTOR_COLOR))
    return tuple(markers)


class PathAhead:
    """The reference path ahead of time t: positions at the multiples of ``step_s`` in (t, t + ahead_s],
    evaluated once each and kept while they are ahead (one or two evaluations per frame, not
    ahead_s / step_s). ``time_of(j)`` is the time of sample j (default ``j * step_s``; the scene node
    passes tick times, so that a sample is the float the reference node evaluates at that tick)."""

    def __init__(self, position_at: Callable[[float], Vec3], ahead_s: float, step_s: float = 0.05,
                 time_of: Callable[[int], float] | None = None):
        if not step_s > 0.0:
            raise ValueError(f"step_s must be positive, got {step_s!r}")
        self.position_at = position_at
        self.ahead_s = ahead_s
        self.step_s = step_s
        self.time_of = time_of if time_of is not None else (lambda j: j * step_s)
        self._points: deque[tuple[int, Vec3]] = deque()  # (grid index, position)

    def points(self, t: float) -> tuple[Vec3, ...]:
        first = math.floor(t / self.step_s + 1e-9) + 1
        last = math.floor((t + self.ahead_s) / self.step_s + 1e-9)
        while self._points and self._points[0][0] < first:
            self._points.popleft()
        nxt = self._points[-1][0] + 1 if self._points else first
        for j in range(max(nxt, first), last + 1):
            self._points.append((j, self.position_at(self.time_of(j))))
        return tuple(p for _, p in self._points)


class SceneBuilder:
    """Builds frames and keeps what they carry across frames (the trail and the reference behind)."""

    def __init__(self, config: SceneConfig):
        self.config = config
        self._vehicle = vehicle_markers(config)
        self._trail: deque[tuple[int, Vec3]] = deque()
        self._behind: deque[tuple[int, Vec3]] = deque()

    def _remember(self, history: deque, stamp_ns: int, point: Vec3, keep_s: float) -> tuple[Vec3, ...]:
        """The points of the last ``keep_s``, one kept every ``history_step_s`` (fewer points to send than
        one per frame; the line looks the same), and the newest point at the end whether kept or not."""
        if not history or stamp_ns - history[-1][0] >= round(self.config.history_step_s * 1e9) - 1:
            history.append((stamp_ns, point))
        oldest = stamp_ns - round(keep_s * 1e9)
        while history and history[0][0] < oldest:
            history.popleft()
        kept = tuple(p for _, p in history)
        return kept if history and history[-1][0] == stamp_ns else (*kept, point)

    def frame(self, stamp_ns: int, position: Vec3, orientation: Quat, reference: Vec3, thrust: Vec3,
              ahead: tuple[Vec3, ...] = ()) -> Frame:
        """The scene at ``stamp_ns``: ``thrust`` is the commanded thrust in world [N]
        (:func:`commanded_thrust`), ``ahead`` the reference positions after the current one."""
        c = self.config
        position, orientation, reference = tuple(position), tuple(orientation), tuple(reference)
        trail = self._remember(self._trail, stamp_ns, position, c.trail_s)
        behind = self._remember(self._behind, stamp_ns, reference, c.behind_s)
        k = c.thrust_scale
        tip = (position[0] + k * thrust[0], position[1] + k * thrust[1], position[2] + k * thrust[2])
        head = 0.06 * c.thrust_arrow_m
        world = (
            MarkerSpec("trail", 0, LINE_STRIP, WORLD_FRAME, scale=(0.01, 0.0, 0.0), color=TRAIL_COLOR, points=trail),
            MarkerSpec("reference_behind", 0, LINE_STRIP, WORLD_FRAME, scale=(0.008, 0.0, 0.0), color=BEHIND_COLOR,
                       points=behind),
            MarkerSpec("reference_ahead", 0, LINE_STRIP, WORLD_FRAME, scale=(0.012, 0.0, 0.0), color=AHEAD_COLOR,
                       points=(reference, *ahead)),
            MarkerSpec("reference", 0, SPHERE, WORLD_FRAME, position=reference, scale=(0.05, 0.05, 0.05),
                       color=REFERENCE_COLOR),
            MarkerSpec("thrust", 0, ARROW, WORLD_FRAME, scale=(0.4 * head, head, 1.5 * head), color=THRUST_COLOR,
                       points=(position, tip)),
        )
        return Frame(stamp_ns, position, orientation, self._vehicle + world)
