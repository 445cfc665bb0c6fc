"""The fault judge's value check (quad_bringup.faults.harness._all_finite) on decoded messages, without ROS:
every float of a message, however nested, in sequences and NumPy arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_bringup.faults.harness import _all_finite
from quad_recording.bag import _typestore


@pytest.fixture(scope="module")
def msg():
    """The message classes the bags are decoded into, by short name."""
    types = _typestore().types
    return lambda name, *fields: types[name](*fields)


def _header(msg):
    return msg("std_msgs/msg/Header", msg("builtin_interfaces/msg/Time", 1, 2), "world")


def _vector(msg, x=0.0):
    return msg("geometry_msgs/msg/Vector3", x, 0.0, 0.0)


def _odometry(msg, x=1.0, covariance=None):
    pose = msg("geometry_msgs/msg/Pose", msg("geometry_msgs/msg/Point", x, 0.0, 0.0),
               msg("geometry_msgs/msg/Quaternion", 0.0, 0.0, 0.0, 1.0))
    twist = msg("geometry_msgs/msg/Twist", _vector(msg), _vector(msg))
    return msg("nav_msgs/msg/Odometry", _header(msg), "base_link",
               msg("geometry_msgs/msg/PoseWithCovariance", pose, np.zeros(36) if covariance is None else covariance),
               msg("geometry_msgs/msg/TwistWithCovariance", twist, np.zeros(36)))


def _trajectory(msg, speed):
    level = msg("geometry_msgs/msg/Quaternion", 0.0, 0.0, 0.0, 1.0)
    transform = msg("geometry_msgs/msg/Transform", _vector(msg), level)
    still = msg("geometry_msgs/msg/Twist", _vector(msg), _vector(msg))
    moving = msg("geometry_msgs/msg/Twist", _vector(msg, speed), _vector(msg))
    points = [msg("trajectory_msgs/msg/MultiDOFJointTrajectoryPoint", [transform], [twist], [still],
                  msg("builtin_interfaces/msg/Duration", 0, k)) for k, twist in enumerate((still, moving))]
    return msg("trajectory_msgs/msg/MultiDOFJointTrajectory", _header(msg), ["quad"], points)


def _joints(msg, names, velocity):
    return msg("sensor_msgs/msg/JointState", _header(msg), names, np.array([0.0]), np.array([velocity]),
               np.array([], dtype=float))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_value_anywhere_is_found(msg, bad):
    assert _all_finite(_odometry(msg))
    assert not _all_finite(_odometry(msg, x=bad))  # a float field, three messages deep
    covariance = np.zeros(36)
    covariance[35] = bad
    assert not _all_finite(_odometry(msg, covariance=covariance))  # in a NumPy array field
    assert _all_finite(_trajectory(msg, 2.0))
    assert not _all_finite(_trajectory(msg, bad))  # in the second point of a sequence of messages
    assert _all_finite(_joints(msg, ["rotor_1"], 500.0))
    assert not _all_finite(_joints(msg, ["rotor_1"], bad))


def test_integers_and_text_are_not_floats(msg):
    assert _all_finite(_joints(msg, ["nan", "inf"], 1.0))
    assert _all_finite(np.array([2**62, -1], dtype=np.int64))  # -1 has the bits of a NaN as a float64
