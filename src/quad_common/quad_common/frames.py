"""Exact conversions between the paper's Euler-angle state and what standard messages carry.

The paper's states are ZYX Euler angles (roll phi, pitch theta, yaw psi) and their rates, with velocity in
the world frame. nav_msgs/Odometry carries a quaternion, body-frame (FLU) velocity and body rates
(REP-103). Every conversion between the two lives here, and the in-process oracle applies the same
round trip as the graph so that a lockstep run reproduces it exactly (see quad_bringup.simulator).

The state <-> odometry conversions take a math backend (quad_common.mathops, default ``SCALAR``: the
``math`` functions, so the nodes' and the oracle's results are unchanged); the Monte Carlo batch runs
them on arrays (``ARRAY``) to apply the sensor noise model in the odometry's own quantities.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from quad_common.mathops import SCALAR


class VehicleState(NamedTuple):
    """The paper's 12 states: world position and velocity, Euler angles and Euler-angle rates."""

    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    phi: float
    theta: float
    psi: float
    phi_dot: float
    theta_dot: float
    psi_dot: float


class ReferenceSample(NamedTuple):
    """The reference at one time: positions [m] and yaw [rad], then their first and second derivatives."""

    x: float
    y: float
    z: float
    psi: float
    x_dot: float
    y_dot: float
    z_dot: float
    psi_dot: float
    x_ddot: float
    y_ddot: float
    z_ddot: float
    psi_ddot: float


class OdometryFields(NamedTuple):
    """What nav_msgs/Odometry carries: pose in ``world``, twist in ``base_link``."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]  # (x, y, z, w)
    linear_body: tuple[float, float, float]
    angular_body: tuple[float, float, float]  # (p, q, r)


def euler_to_quaternion(phi: float, theta: float, psi: float, ops=SCALAR) -> tuple[float, float, float, float]:
    """ZYX Euler angles to a unit quaternion (x, y, z, w): R = Rz(psi) Ry(theta) Rx(phi)."""
    cos, sin = ops.cos, ops.sin
    cr, sr = cos(0.5 * phi), sin(0.5 * phi)
    cp, sp = cos(0.5 * theta), sin(0.5 * theta)
    cy, sy = cos(0.5 * psi), sin(0.5 * psi)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def quaternion_to_euler(qx: float, qy: float, qz: float, qw: float, ops=SCALAR) -> tuple[float, float, float]:
    """Unit quaternion (x, y, z, w) to ZYX Euler angles; yaw in (-pi, pi], pitch in [-pi/2, pi/2]."""
    phi = ops.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    theta = ops.asin(ops.clip(2.0 * (qw * qy - qz * qx), -1.0, 1.0))
    psi = ops.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return phi, theta, psi


def euler_rates_to_body_rates(phi, theta, phi_dot, theta_dot, psi_dot, ops=SCALAR):
    """Body rates (p, q, r) from Euler-angle rates: omega_body = W(phi, theta) eta_dot."""
    sphi, cphi = ops.sin(phi), ops.cos(phi)
    stheta, ctheta = ops.sin(theta), ops.cos(theta)
    p = phi_dot - psi_dot * stheta
    q = theta_dot * cphi + psi_dot * sphi * ctheta
    r = -theta_dot * sphi + psi_dot * cphi * ctheta
    return p, q, r


def body_rates_to_euler_rates(phi, theta, p, q, r, ops=SCALAR):
    """Euler-angle rates from body rates: the inverse of W, singular at theta = +-pi/2."""
    sphi, cphi = ops.sin(phi), ops.cos(phi)
    ctheta = ops.cos(theta)
    ttheta = ops.tan(theta)
    qs_rc = q * sphi + r * cphi
    return p + qs_rc * ttheta, q * cphi - r * sphi, qs_rc / ctheta


def rotation_matrix(phi, theta, psi, ops=SCALAR):
    """Body-to-world rotation R = Rz(psi) Ry(theta) Rx(phi), as three rows."""
    sphi, cphi = ops.sin(phi), ops.cos(phi)
    stheta, ctheta = ops.sin(theta), ops.cos(theta)
    spsi, cpsi = ops.sin(psi), ops.cos(psi)
    return (
        (cpsi * ctheta, cpsi * stheta * sphi - spsi * cphi, cpsi * stheta * cphi + spsi * sphi),
        (spsi * ctheta, spsi * stheta * sphi + cpsi * cphi, spsi * stheta * cphi - cpsi * sphi),
        (-stheta, ctheta * sphi, ctheta * cphi),
    )


def world_to_body(rot, vx, vy, vz):
    """v_body = R^T v_world."""
    return (
        rot[0][0] * vx + rot[1][0] * vy + rot[2][0] * vz,
        rot[0][1] * vx + rot[1][1] * vy + rot[2][1] * vz,
        rot[0][2] * vx + rot[1][2] * vy + rot[2][2] * vz,
    )


def body_to_world(rot, bx, by, bz):
    """v_world = R v_body."""
    return (
        rot[0][0] * bx + rot[0][1] * by + rot[0][2] * bz,
        rot[1][0] * bx + rot[1][1] * by + rot[1][2] * bz,
        rot[2][0] * bx + rot[2][1] * by + rot[2][2] * bz,
    )


def state_to_odometry(s: VehicleState, ops=SCALAR) -> OdometryFields:
    rot = rotation_matrix(s.phi, s.theta, s.psi, ops)
    return OdometryFields(
        (s.x, s.y, s.z),
        euler_to_quaternion(s.phi, s.theta, s.psi, ops),
        world_to_body(rot, s.vx, s.vy, s.vz),
        euler_rates_to_body_rates(s.phi, s.theta, s.phi_dot, s.theta_dot, s.psi_dot, ops),
    )


def odometry_to_state(o: OdometryFields, ops=SCALAR) -> VehicleState:
    phi, theta, psi = quaternion_to_euler(*o.orientation, ops=ops)
    rot = rotation_matrix(phi, theta, psi, ops)
    vx, vy, vz = body_to_world(rot, *o.linear_body)
    phi_dot, theta_dot, psi_dot = body_rates_to_euler_rates(phi, theta, *o.angular_body, ops=ops)
    return VehicleState(*o.position, vx, vy, vz, phi, theta, psi, phi_dot, theta_dot, psi_dot)


def quaternion_multiply(a, b):
    """The Hamilton product a b of quaternions (x, y, z, w): rotation b, then a (in the fixed frame)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def measured(s: VehicleState) -> VehicleState:
    """What a controller sees of the true state after the odometry round trip (round-off only)."""
    return odometry_to_state(state_to_odometry(s))


class Wrench(NamedTuple):
    """What geometry_msgs/Wrench carries for the commands: force.z = u1, torque = (l u2, l u3, u4)."""

    force_z: float
    torque_x: float
    torque_y: float
    torque_z: float


def inputs_to_wrench(arm_length: float, u1, u2, u3, u4) -> Wrench:
    """The paper's inputs (u2, u3 are rotor force differences) to body force and torques."""
    return Wrench(u1, arm_length * u2, arm_length * u3, u4)


def wrench_to_inputs(arm_length: float, w: Wrench):
    """Inverse of :func:`inputs_to_wrench`."""
    return w.force_z, w.torque_x / arm_length, w.torque_y / arm_length, w.torque_z


def yaw_to_quaternion(psi: float) -> tuple[float, float, float, float]:
    """A pure yaw rotation as a quaternion (x, y, z, w): how a reference point carries psi_d."""
    return 0.0, 0.0, math.sin(0.5 * psi), math.cos(0.5 * psi)


def quaternion_to_yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    """The yaw of a quaternion (exact inverse of :func:`yaw_to_quaternion` up to round-off)."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


# A message's values, flat and in the order of its field table in quad_common.validation (what
# quad_common.cdr decodes from bytes and validation's readers take from message objects), as the laws'
# tuples.

def odometry_from_values(v) -> OdometryFields:
    """Odometry's 13 values (position x, y, z; orientation x, y, z, w; body velocity; body rates)."""
    return OdometryFields(v[0:3], v[3:7], v[7:10], v[10:13])


def wrench_from_values(v) -> Wrench:
    """A wrench command's six values (force x, y, z; torque x, y, z): force.z = u1 and the torques."""
    return Wrench(v[2], v[3], v[4], v[5])


def reference_from_values(v) -> ReferenceSample:
    """A reference point's 15 values (translation x, y, z; rotation x, y, z, w; linear velocity x, y, z;
    yaw rate; linear acceleration x, y, z; yaw acceleration) as a ReferenceSample."""
    return ReferenceSample(v[0], v[1], v[2], quaternion_to_yaw(v[3], v[4], v[5], v[6]),
                           v[7], v[8], v[9], v[10], v[11], v[12], v[13], v[14])


def reference_roundtrip(sample):
    """A reference sample as the nodes receive it: psi_d travels as a yaw quaternion; every other value
    is carried as is. Returns a sample of the same type."""
    return sample._replace(psi=quaternion_to_yaw(*yaw_to_quaternion(sample.psi)))
