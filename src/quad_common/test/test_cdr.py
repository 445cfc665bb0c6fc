"""Decoding messages from their CDR bytes gives exactly what rclpy's own deserialization gives."""

import math
import struct

import pytest
from geometry_msgs.msg import AccelStamped, WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory

from quad_common import cdr, messages
from quad_common.frames import OdometryFields, ReferenceSample, Wrench, odometry_from_values, reference_from_values
from quad_common.validation import reference_point_values

value = st.floats(allow_nan=False, allow_infinity=False, width=64)
any_value = st.floats(width=64)  # NaN and inf decode too: rejecting them is the receiver's job
stamp = st.integers(0, 2**31 - 1).map(lambda s: s * 1_000_000_000) | st.integers(0, 2**62)
# ROS strings are C strings: rclpy's serializer stops at an embedded NUL, so a frame id never holds one.
frame = st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=12)  # UTF-8: no lone surrogates


def same(a, b) -> bool:
    """Bitwise equality of two float sequences (NaN equals NaN)."""
    return all(struct.pack("<d", x) == struct.pack("<d", y) for x, y in zip(a, b, strict=True))


@settings(max_examples=200, deadline=None)
@given(ns=st.integers(0, 2**31 * 10**9 - 1), v=st.lists(any_value, min_size=13, max_size=13), f1=frame, f2=frame)
def test_odometry_matches_rclpy(ns, v, f1, f2):
    msg = messages.odometry_msg(OdometryFields(v[0:3], v[3:7], v[7:10], v[10:13]), ns)
    msg.header.frame_id, msg.child_frame_id = f1, f2  # string lengths move every later field
    msg.pose.covariance[7] = 1.5
    data = serialize_message(msg)
    got_ns, got = cdr.odometry(data)
    want = messages.odometry_fields(deserialize_message(data, Odometry))
    assert got_ns == ns
    for a, b in zip(odometry_from_values(got), want, strict=True):
        assert same(a, b)


@settings(max_examples=100, deadline=None)
@given(ns=st.integers(0, 2**40), v=st.lists(value, min_size=6, max_size=6), f=frame)
def test_small_stamped_messages_match_rclpy(ns, v, f):
    vec = messages.vector3_msg(ns, f, *v[:3])
    assert cdr.vector3_stamped(serialize_message(vec)) == (ns, tuple(v[:3]))
    accel = messages.accel_msg(ns, *v[:3])
    accel.accel.angular.x, accel.accel.angular.y, accel.accel.angular.z = v[3:]
    data = serialize_message(accel)
    back = deserialize_message(data, AccelStamped).accel
    assert cdr.accel_stamped(data) == (ns, (back.linear.x, back.linear.y, back.linear.z))
    wrench = messages.disturbance_msg(ns, v)
    wrench.header.frame_id = f
    data = serialize_message(wrench)
    assert cdr.wrench_stamped(data) == (ns, tuple(v))
    cmd = messages.wrench_fields(deserialize_message(serialize_message(messages.wrench_msg(ns, Wrench(*v[:4]))),
                                                     WrenchStamped))
    assert cmd == Wrench(*v[:4])


@settings(max_examples=100, deadline=None)
@given(ns=st.integers(0, 2**40), n=st.integers(1, 7), data=st.data())
def test_reference_points_match_messages_reference_point(ns, n, data):
    samples = [ReferenceSample(*data.draw(st.lists(value, min_size=12, max_size=12)))
               for _ in range(n)]
    samples = [s._replace(psi=math.remainder(s.psi, 2 * math.pi)) if math.isfinite(s.psi) else s for s in samples]
    msg = messages.reference_msg(samples, ns, 2_000_000)
    raw = serialize_message(msg)
    got_ns, got = cdr.reference_points(raw)
    back = deserialize_message(raw, MultiDOFJointTrajectory)
    assert got_ns == ns
    assert got == [reference_point_values(p) for p in back.points]
    assert [reference_from_values(v) for v in got] == [messages.reference_point(back, j) for j in range(n)]
    finite = [s for s in samples if all(math.isfinite(c) for c in s)]
    assert all(abs(math.remainder(reference_from_values(v).psi - s.psi, 2 * math.pi)) < 1e-9
               for v, s in zip(got, samples) if s in finite)


def test_big_endian_and_xcdr2_layouts_decode():
    """rosbags writes big-endian CDR on request; XCDR2 aligns doubles to 4 only."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    Odom = store.types["nav_msgs/msg/Odometry"]
    ns = 12_345_678_901
    odom = messages.odometry_msg(OdometryFields((1.0, 2.0, 3.0), (0.1, 0.2, 0.3, 0.9), (4.0, 5.0, 6.0),
                                                (7.0, 8.0, 9.0)), ns)
    little = serialize_message(odom)
    rb = store.deserialize_cdr(little, "nav_msgs/msg/Odometry")
    assert isinstance(rb, Odom)
    big = store.serialize_cdr(rb, "nav_msgs/msg/Odometry", little_endian=False)
    assert big[:2] == b"\x00\x00"
    assert cdr.odometry(big) == cdr.odometry(little)

    # XCDR2, little endian, by hand: Header (stamp, frame "w"), then a double aligned to 4, not 8.
    xcdr2 = b"\x00\x07\x00\x00" + struct.pack("<iI", 3, 4) + struct.pack("<I", 2) + b"w\x00" + b"\x00\x00" \
        + struct.pack("<3d", 1.0, 2.0, 3.0)
    assert cdr.vector3_stamped(xcdr2) == (3_000_000_004, (1.0, 2.0, 3.0))


def test_stamp_ns_of_every_stamped_type():
    ns = 7_000_000_005
    for msg in (messages.clock_msg(ns), messages.vector3_msg(ns, "w", 1, 2, 3)):
        assert cdr.stamp_ns(serialize_message(msg)) == ns


@pytest.mark.parametrize("decode, msg", [
    (cdr.odometry, messages.odometry_msg(OdometryFields((0,) * 3, (0, 0, 0, 1), (0,) * 3, (0,) * 3), 5)),
    (cdr.reference_points, messages.reference_msg([ReferenceSample(*([0.5] * 12))] * 3, 5, 1)),
    (cdr.wrench_stamped, messages.wrench_msg(5, Wrench(1, 2, 3, 4))),
])
def test_every_truncation_is_a_cdr_error(decode, msg):
    data = serialize_message(msg)
    decode(data)
    for cut in range(len(data)):
        with pytest.raises(cdr.CdrError):
            decode(data[:cut])


@pytest.mark.parametrize("data, words", [
    (b"", "encapsulation"),
    (b"\x00\x03\x00\x00" + bytes(40), "not plain CDR"),          # parameter list: no fixed layout
    (b"\x00\x01\x00\x00" + struct.pack("<iI", 1, 1_000_000_000), "out of range"),
    (b"\x00\x01\x00\x00" + struct.pack("<iII", 1, 0, 2**31) + bytes(40), "runs past the end"),
])
def test_malformed_messages_are_refused_with_the_reason(data, words):
    with pytest.raises(cdr.CdrError, match=words):
        cdr.vector3_stamped(data)


def test_a_reference_point_without_a_transform_is_refused():
    msg = messages.reference_msg([ReferenceSample(*([0.5] * 12))], 5, 1)
    msg.points[0].transforms = []
    with pytest.raises(cdr.CdrError, match="no transform"):
        cdr.reference_points(serialize_message(msg))


def test_negative_stamp_is_not_a_log_time():
    with pytest.raises(cdr.CdrError, match="not a valid log time"):
        cdr.stamp_ns(b"\x00\x01\x00\x00" + struct.pack("<iI", -1, 0))


@settings(max_examples=150, deadline=None)
@given(ns=st.integers(0, 2**40), v=st.lists(any_value, min_size=4, max_size=4), f=frame,
       names=st.lists(st.text(max_size=9), max_size=5), position=st.lists(value, max_size=5),
       effort=st.lists(value, max_size=5))
def test_rotor_telemetry_matches_rclpy(ns, v, f, names, position, effort):
    from sensor_msgs.msg import JointState

    msg = messages.rotor_speeds_msg(ns, v)
    msg.header.frame_id, msg.name, msg.position, msg.effort = f, names, position, effort  # every layout around
    data = serialize_message(msg)
    got_ns, got = cdr.joint_state(data)
    assert got_ns == ns and same(got, tuple(deserialize_message(data, JointState).velocity))


def test_rotor_telemetry_with_another_number_of_joints_is_refused():
    from sensor_msgs.msg import JointState

    msg = JointState(name=["rotor_1"], velocity=[200.0])
    with pytest.raises(cdr.CdrError, match="4"):
        cdr.joint_state(serialize_message(msg))
    assert messages.rotor_speeds_msg(0, (1.0, 2.0, 3.0, 4.0)).name == list(messages.ROTOR_JOINTS)


@settings(max_examples=100, deadline=None)
@given(ns=st.integers(0, 2**31 * 10**9 - 1), v=st.lists(any_value, min_size=13, max_size=13), f=frame)
def test_encoders_write_the_bytes_rclpy_writes(ns, v, f):
    """What the nodes publish with quad_common.cdr.Encoder equals rclpy's serialization of the message
    object, cut to its exact size (rmw pads serialize_message's buffer to whole 8-byte words)."""
    from rosbags.typesys import Stores, get_typestore

    from quad_common.validation import (
        ACCEL_FIELDS,
        ESTIMATE_FIELDS,
        IMU_FIELDS,
        ODOMETRY_FIELDS,
        ROTOR_FIELDS,
        WRENCH_FIELDS,
        values_reader,
    )

    store = get_typestore(Stores.ROS2_JAZZY)
    fields = odometry_from_values(v)
    zero = odometry_from_values((0.0,) * 13)
    cases = [
        (messages.odometry_msg(zero, 0), ODOMETRY_FIELDS, v, messages.odometry_msg(fields, ns)),
        (messages.imu_msg(zero, (0.0,) * 3, 0), IMU_FIELDS, (*v[3:7], *v[10:13], *v[0:3]),
         messages.imu_msg(fields, v[0:3], ns)),
        (messages.rotor_speeds_msg(0, (0.0,) * 4), ROTOR_FIELDS, v[:4], messages.rotor_speeds_msg(ns, v[:4])),
        (messages.vector3_msg(0, f, 0.0, 0.0, 0.0), ESTIMATE_FIELDS, v[:3], messages.vector3_msg(ns, f, *v[:3])),
        (messages.accel_msg(0, 0.0, 0.0, 0.0), ACCEL_FIELDS, v[:3], messages.accel_msg(ns, *v[:3])),
        (messages.disturbance_msg(0, (0.0,) * 6), WRENCH_FIELDS, v[:6], messages.disturbance_msg(ns, v[:6])),
        (messages.clock_msg(0), (), (), messages.clock_msg(ns)),
    ]
    for template, table, values, expected in cases:
        data = messages.encoder(template, table).encode(ns, values)
        want = serialize_message(expected)
        assert len(data) == cdr.serialized_size(expected) and 0 <= len(want) - len(data) < 8
        back = deserialize_message(data, type(expected))
        assert cdr.stamp_ns(data) == ns
        if table:  # every value, bit for bit (alignment padding may hold anything)
            assert back.header.frame_id == expected.header.frame_id
            assert same(values_reader(table)(back), values_reader(table)(expected))
        store.deserialize_cdr(data, type(expected).__module__.split(".")[0] + "/msg/" + type(expected).__name__)
