"""Plausibility of incoming messages: one table of bounds per topic and field kind (pure, no rclpy).

Every node checks each input message before it uses it (quad_common.input_checks.InputChecks.subscribe).
A message is *implausible* when a float field is NaN, infinite or beyond the bound of its kind, or when
its structure is unusable (a reference without points). The bounds are "absurd magnitude" limits: far
beyond anything a healthy run produces, so with no faults no message is ever rejected and the graph stays
bit-identical to the oracle. They are derived from the nominal model where the model has a scale:

* forces: ``ABSURD_FACTOR`` times the weight m g; torques: that force times the arm length l;
* accelerations (Vx, Vy, Vz, reference accelerations, specific force): ``ABSURD_FACTOR`` times g;
* angular accelerations (the observer's estimate, psi_d''): the torque bound over the smallest inertia;
* position, speed and rate have no model scale: they are fixed at ``MAX_POSITION_M``, ``MAX_SPEED_M_S`` and
  ``MAX_RATE_RAD_S``, 200, 20 and 20 times the plant's default failure limits (50 m, 50 m/s, 50 rad/s); the
  plant refuses limits beyond these bounds (quad_plant.params), so the plant always ends a run before
  its state becomes implausible to the controllers;
* quaternions: every component within ``1 + QUATERNION_NORM_TOL`` and the norm within
  ``QUATERNION_NORM_TOL`` of 1 (the plant and the reference send unit quaternions, exact to round-off);
* rotor speeds: ``ABSURD_FACTOR`` times the rotor speed limit ``model.rotor_speed_max`` (the plant never
  exceeds the limit itself).

Cost (measured, docs/faults.md): an Odometry or wrench check about 2 us, a 5-point reference (outer rate
only) about 14 us.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ABSURD_FACTOR = 1000.0  # x the model's own scale (weight, g): no controller output comes near it
MAX_POSITION_M = 1.0e4
MAX_SPEED_M_S = 1.0e3
MAX_RATE_RAD_S = 1.0e3
QUATERNION_NORM_TOL = 1.0e-6

KINDS = ("position", "velocity", "angular_rate", "quaternion", "acceleration", "angular_acceleration",
         "force", "torque", "rotor_speed")


@dataclass(frozen=True)
class Rejection:
    """Why a message was rejected: the field (a dotted path into the message) and its value."""

    field: str
    value: float | str
    reason: str  # "non-finite", "beyond +-BOUND (kind)", "quaternion norm ...", "structure"

    def __str__(self) -> str:
        return f"{self.field} = {self.value!r}: {self.reason}"


@dataclass(frozen=True)
class Bounds:
    """The largest plausible |value| of each field kind."""

    position: float
    velocity: float
    angular_rate: float
    quaternion: float
    acceleration: float
    angular_acceleration: float
    force: float
    torque: float
    rotor_speed: float

    @classmethod
    def from_params(cls, values) -> Bounds:
        """From the shared model parameters (``model.*``) every node has."""
        weight = values["model.mass"] * values["model.gravity"]
        force = ABSURD_FACTOR * weight
        torque = force * values["model.arm_length"]
        inertia = min(values["model.inertia_x"], values["model.inertia_y"], values["model.inertia_z"])
        return cls(position=MAX_POSITION_M, velocity=MAX_SPEED_M_S, angular_rate=MAX_RATE_RAD_S,
                   quaternion=1.0 + QUATERNION_NORM_TOL, acceleration=ABSURD_FACTOR * values["model.gravity"],
                   angular_acceleration=torque / inertia, force=force, torque=torque,
                   rotor_speed=ABSURD_FACTOR * values["model.rotor_speed_max"])


# Field tables: per message layout, the (dotted path, kind) of every float field a node reads.
_XYZ = ("x", "y", "z")
_QUAT = ("x", "y", "z", "w")


def _group(prefix: str, names, kind: str):
    return tuple((f"{prefix}.{n}", kind) for n in names)


ODOMETRY_FIELDS = (_group("pose.pose.position", _XYZ, "position")
                   + _group("pose.pose.orientation", _QUAT, "quaternion")
                   + _group("twist.twist.linear", _XYZ, "velocity")
                   + _group("twist.twist.angular", _XYZ, "angular_rate"))
IMU_FIELDS = (_group("orientation", _QUAT, "quaternion") + _group("angular_velocity", _XYZ, "angular_rate")
              + _group("linear_acceleration", _XYZ, "acceleration"))
ACCEL_FIELDS = _group("accel.linear", _XYZ, "acceleration")
ESTIMATE_FIELDS = _group("vector", _XYZ, "angular_acceleration")
WRENCH_FIELDS = _group("wrench.force", _XYZ, "force") + _group("wrench.torque", _XYZ, "torque")
ROTOR_COUNT = 4
ROTOR_FIELDS = tuple((f"velocity[{i}]", "rotor_speed") for i in range(ROTOR_COUNT))
REFERENCE_POINT_FIELDS = (_group("transforms[0].translation", _XYZ, "position")
                          + _group("transforms[0].rotation", _QUAT, "quaternion")
                          + _group("velocities[0].linear", _XYZ, "velocity")
                          + (("velocities[0].angular.z", "angular_rate"),)
                          + _group("accelerations[0].linear", _XYZ, "acceleration")
                          + (("accelerations[0].angular.z", "angular_acceleration"),))

#: Topic name -> field table. The one place that says what a plausible input message is.
TOPIC_FIELDS = {
    "/quad/odom": ODOMETRY_FIELDS,
    "/quad/odom_outer": ODOMETRY_FIELDS,
    "/quad/imu": IMU_FIELDS,
    "/quad/cmd/accel_z": ACCEL_FIELDS,
    "/quad/cmd/accel_xy": ACCEL_FIELDS,
    "/quad/cmd/accel_unallocated": ACCEL_FIELDS,
    "/quad/rotor_speeds": ROTOR_FIELDS,
    "/quad/ground_truth": ODOMETRY_FIELDS,
    "/quad/disturbance_estimate": ESTIMATE_FIELDS,
    "/quad/cmd/wrench": WRENCH_FIELDS,
    "/quad/reference": REFERENCE_POINT_FIELDS,  # per point (MultiDOFJointTrajectory)
}


def _vec(v) -> tuple:
    return (v.x, v.y, v.z)


def _quat(q) -> tuple:
    return (q.x, q.y, q.z, q.w)


# Readers: one per message layout, returning the floats of its field table in the table's order (what
# quad_common.cdr decodes from bytes; quad_common.frames turns them into the laws' tuples). Written out
# by hand: a generic attribute walk per field cost 9 us per Odometry, these about 1 us.
def odometry_values(m) -> tuple:
    pose, twist = m.pose.pose, m.twist.twist
    return (*_vec(pose.position), *_quat(pose.orientation), *_vec(twist.linear), *_vec(twist.angular))


def _imu_values(m) -> tuple:
    return (*_quat(m.orientation), *_vec(m.angular_velocity), *_vec(m.linear_acceleration))


def reference_point_values(p) -> tuple:
    t, v, a = p.transforms[0], p.velocities[0], p.accelerations[0]
    return (*_vec(t.translation), *_quat(t.rotation), *_vec(v.linear), v.angular.z, *_vec(a.linear), a.angular.z)


def wrench_values(m) -> tuple:
    return (*_vec(m.wrench.force), *_vec(m.wrench.torque))


def rotor_speed_values(m) -> tuple:
    """The four rotor speeds of a JointState (a message with another number of them is cut or padded
    with NaN, so the check rejects it)."""
    v = tuple(m.velocity[:ROTOR_COUNT])
    return v + (math.nan,) * (ROTOR_COUNT - len(v))


_READERS = {
    ODOMETRY_FIELDS: odometry_values,
    IMU_FIELDS: _imu_values,
    ACCEL_FIELDS: lambda m: _vec(m.accel.linear),
    ESTIMATE_FIELDS: lambda m: _vec(m.vector),
    WRENCH_FIELDS: wrench_values,
    ROTOR_FIELDS: rotor_speed_values,
    REFERENCE_POINT_FIELDS: reference_point_values,
}


def values_reader(fields):
    """The reader of a field table's message layout: message object -> its float values, in order."""
    return _READERS[fields]


class MessageCheck:
    """The plausibility check of one topic's messages: ``check(msg)`` is None or a :class:`Rejection`.

    Built once per subscription: the field table is resolved to one reader and a tuple of bounds up
    front, so the per-message work is one read and one comparison per field."""

    def __init__(self, topic_name: str, bounds: Bounds):
        if topic_name not in TOPIC_FIELDS:
            raise KeyError(f"no plausibility table for topic {topic_name!r} (known: {', '.join(TOPIC_FIELDS)})")
        self.topic = topic_name
        fields = TOPIC_FIELDS[topic_name]
        self._read = values_reader(fields)
        self._paths = tuple(path for path, _ in fields)
        self._kinds = tuple(kind for _, kind in fields)
        self._bounds = tuple(getattr(bounds, kind) for kind in self._kinds)
        # Index of the first component of each quaternion group, for the norm check.
        self._quaternions = tuple(i for i, kind in enumerate(self._kinds)
                                  if kind == "quaternion" and (i == 0 or self._kinds[i - 1] != "quaternion"))
        self._points = topic_name == "/quad/reference"

    def check(self, msg) -> Rejection | None:
        if self._points:
            points = msg.points
            if not points:
                return Rejection("points", "[]", "structure: no trajectory point")
            for j, point in enumerate(points):
                if not (point.transforms and point.velocities and point.accelerations):
                    return Rejection(f"points[{j}]", "", "structure: transforms, velocities and accelerations "
                                     "must each hold one entry")
                bad = self._check_values(self._read(point))
                if bad is not None:
                    return Rejection(f"points[{j}].{bad.field}", bad.value, bad.reason)
            return None
        return self._check_values(self._read(msg))

    def check_values(self, values) -> Rejection | None:
        """The same check on a message already decoded to its values (quad_common.cdr, whose decoders
        return them in this table's order; a reference: one tuple per point, structure checked there)."""
        if not self._points:
            return self._check_values(values)
        if not values:
            return Rejection("points", "[]", "structure: no trajectory point")
        for j, point in enumerate(values):
            bad = self._check_values(point)
            if bad is not None:
                return Rejection(f"points[{j}].{bad.field}", bad.value, bad.reason)
        return None

    def _check_values(self, values) -> Rejection | None:
        for value, bound in zip(values, self._bounds):
            if not -bound <= value <= bound:  # False for NaN as well
                return self._rejection(values)
        for i in self._quaternions:
            x, y, z, w = values[i:i + 4]
            if abs(x * x + y * y + z * z + w * w - 1.0) > 2.0 * QUATERNION_NORM_TOL:
                return Rejection(self._paths[i].rsplit(".", 1)[0], math.sqrt(x * x + y * y + z * z + w * w),
                                 f"quaternion norm not within {QUATERNION_NORM_TOL:g} of 1")
        return None

    def _rejection(self, values) -> Rejection:
        for path, kind, value, bound in zip(self._paths, self._kinds, values, self._bounds):
            if not math.isfinite(value):
                return Rejection(path, value, "non-finite")
            if abs(value) > bound:
                return Rejection(path, value, f"beyond +-{bound:g} ({kind})")
        raise AssertionError("no field out of bounds")  # pragma: no cover - called only after one was


def checker(topic_name: str, values) -> MessageCheck:
    """The check of a topic's messages with bounds from a node's validated parameters."""
    return MessageCheck(topic_name, Bounds.from_params(values))
