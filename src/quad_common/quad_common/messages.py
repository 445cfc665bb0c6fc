"""Standard ROS 2 messages to and from the laws' plain values.

The arithmetic of every conversion lives in quad_common.frames (pure, shared with the oracle); this
module only moves numbers in and out of message fields, so nodes stay thin.

Every builder takes an optional ``out``: a message the same builder returned earlier, refilled in place
and returned instead of a new one. A node that publishes one message per tick keeps one per publisher
and saves building the nested message objects every tick (an Odometry is a dozen Python objects and
two numpy arrays: about 13 us new, 2 us refilled). Publishing serializes the message at once, so
refilling it for the next tick never alters what was sent. Fields a builder does not set keep the
values it gave them when it built ``out``.
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, Transform, Twist, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from quad_common import cdr
from quad_common.frames import (
    OdometryFields,
    ReferenceSample,
    Wrench,
    odometry_from_values,
    reference_from_values,
    wrench_from_values,
    yaw_to_quaternion,
)
from quad_common.topics import BODY_FRAME, WORLD_FRAME
from quad_common.validation import odometry_values, reference_point_values, wrench_values

NS = 1_000_000_000
REFERENCE_JOINT = BODY_FRAME  # MultiDOFJointTrajectory names the body whose pose is commanded
ROTOR_JOINTS = ("rotor_1", "rotor_2", "rotor_3", "rotor_4")  # the mixer's rotors (paper-notes M4)


def stamp(ns: int) -> Time:
    return Time(sec=ns // NS, nanosec=ns % NS)


def set_stamp(t: Time, ns: int) -> Time:
    """``t`` set to ``ns`` in place (what :func:`stamp` builds, without building it)."""
    t.sec, t.nanosec = ns // NS, ns % NS
    return t


def stamp_ns(t: Time) -> int:
    return t.sec * NS + t.nanosec


def clock_msg(ns: int, out: Clock | None = None) -> Clock:
    if out is None:
        return Clock(clock=stamp(ns))
    set_stamp(out.clock, ns)
    return out


def odometry_msg(fields: OdometryFields, ns: int, out: Odometry | None = None) -> Odometry:
    msg = Odometry() if out is None else out
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = BODY_FRAME
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = fields.position
    q.x, q.y, q.z, q.w = fields.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    v.x, v.y, v.z = fields.linear_body
    w.x, w.y, w.z = fields.angular_body
    return msg


def encoder(template, fields) -> cdr.Encoder:
    """A quad_common.cdr.Encoder of ``template`` (a message built by one of the builders here, constant
    fields set) for the float fields of a field table of quad_common.validation (``fields``), whose
    values ``encode`` then takes in the table's order. The nodes publish their per-tick messages this
    way: the same bytes as the message object, a fifth of rclpy's cost."""
    return cdr.Encoder(template, tuple(path for path, _ in fields))


def odometry_values_of(fields: OdometryFields) -> tuple:
    """OdometryFields flat, in the order of validation.ODOMETRY_FIELDS (what an odometry encoder takes)."""
    return (*fields.position, *fields.orientation, *fields.linear_body, *fields.angular_body)


def set_covariances(msg, *covariances) -> None:
    """Fill an Odometry's (pose, twist) or an Imu's (orientation, angular velocity, linear acceleration)
    covariance fields (row-major lists, quad_plant.sensor_noise): set once, they stay when the message
    is refilled."""
    if isinstance(msg, Odometry):
        msg.pose.covariance, msg.twist.covariance = covariances
    else:
        msg.orientation_covariance, msg.angular_velocity_covariance, msg.linear_acceleration_covariance = covariances


def odometry_fields(msg: Odometry) -> OdometryFields:
    return odometry_from_values(odometry_values(msg))


def imu_msg(fields: OdometryFields, specific_force_body, ns: int, out: Imu | None = None) -> Imu:
    msg = Imu() if out is None else out
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = BODY_FRAME
    q = msg.orientation
    q.x, q.y, q.z, q.w = fields.orientation
    w = msg.angular_velocity
    w.x, w.y, w.z = fields.angular_body
    a = msg.linear_acceleration
    a.x, a.y, a.z = specific_force_body
    return msg


def rotor_speeds_msg(ns: int, speeds, out: JointState | None = None) -> JointState:
    """Rotor telemetry: joints rotor_1..rotor_4 with their speeds [rad/s] as velocity."""
    msg = JointState(name=list(ROTOR_JOINTS)) if out is None else out
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = BODY_FRAME
    msg.velocity = [float(w) for w in speeds]
    return msg


def reference_msg(samples, first_ns: int, step_ns: int,
                  out: MultiDOFJointTrajectory | None = None) -> MultiDOFJointTrajectory:
    """One point per inner tick of the coming outer period; point j applies at first_ns + j step_ns."""
    samples = list(samples)
    if out is None or len(out.points) != len(samples):
        out = MultiDOFJointTrajectory()
        out.points = [MultiDOFJointTrajectoryPoint(transforms=[Transform()], velocities=[Twist()],
                                                   accelerations=[Twist()], time_from_start=Duration())
                      for _ in samples]
    msg = out
    set_stamp(msg.header.stamp, first_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.joint_names = [REFERENCE_JOINT]
    for j, (s, point) in enumerate(zip(samples, msg.points)):
        transform, velocity, acceleration = point.transforms[0], point.velocities[0], point.accelerations[0]
        transform.translation.x, transform.translation.y, transform.translation.z = s.x, s.y, s.z
        r = transform.rotation
        r.x, r.y, r.z, r.w = yaw_to_quaternion(s.psi)
        velocity.linear.x, velocity.linear.y, velocity.linear.z = s.x_dot, s.y_dot, s.z_dot
        velocity.angular.z = s.psi_dot
        acceleration.linear.x, acceleration.linear.y, acceleration.linear.z = s.x_ddot, s.y_ddot, s.z_ddot
        acceleration.angular.z = s.psi_ddot
        offset = j * step_ns
        d = point.time_from_start
        d.sec, d.nanosec = offset // NS, offset % NS
    return msg


def reference_point(msg: MultiDOFJointTrajectory, j: int) -> ReferenceSample:
    """Point j of a reference message."""
    return reference_from_values(reference_point_values(msg.points[j]))


def accel_msg(ns: int, x: float, y: float, z: float, out: AccelStamped | None = None) -> AccelStamped:
    msg = AccelStamped() if out is None else out
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = WORLD_FRAME
    msg.accel.linear.x, msg.accel.linear.y, msg.accel.linear.z = x, y, z
    return msg


def vector3_msg(ns: int, frame: str, x: float, y: float, z: float,
                out: Vector3Stamped | None = None) -> Vector3Stamped:
    msg = Vector3Stamped() if out is None else out
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    msg.vector.x, msg.vector.y, msg.vector.z = x, y, z
    return msg


def wrench_msg(ns: int, w: Wrench, frame: str = BODY_FRAME, out: WrenchStamped | None = None) -> WrenchStamped:
    msg = WrenchStamped() if out is None else out
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    msg.wrench.force.z = w.force_z
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = w.torque_x, w.torque_y, w.torque_z
    return msg


def wrench_fields(msg: WrenchStamped) -> Wrench:
    return wrench_from_values(wrench_values(msg))


def disturbance_msg(ns: int, values, out: WrenchStamped | None = None) -> WrenchStamped:
    """The true disturbance (Dx, Dy, Dz) in force, (Dphi, Dtheta, Dpsi) in torque (accelerations)."""
    msg = WrenchStamped() if out is None else out
    set_stamp(msg.header.stamp, ns)
    msg.header.frame_id = WORLD_FRAME
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = values
    return msg


LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR,
          "stale": DiagnosticStatus.STALE}


def diagnostics_msg(ns: int, node: str, level: str, message: str, values: dict) -> DiagnosticArray:
    status = DiagnosticStatus(level=LEVELS[level], name=node, message=message, hardware_id="quad_sim",
                              values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp(ns)
    return msg
