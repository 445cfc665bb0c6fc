"""The scene as ROS messages (quad_viz.markers), their stamps, and the schema text the bridge advertises."""

from __future__ import annotations

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from visualization_msgs.msg import Marker, MarkerArray

from quad_common import cdr
from quad_common.model import QuadrotorParams
from quad_common.schemas import message_definition
from quad_common.topics import ALL_TOPICS, SCENE
from quad_viz import markers, scene
from quad_viz.scene import SceneBuilder, SceneConfig, commanded_thrust

MODEL = QuadrotorParams()
CONFIG = SceneConfig(arm_length=MODEL.arm_length, mass=MODEL.mass, gravity=MODEL.gravity)


def _frame(stamp_ns=1_234_000_000):
    builder = SceneBuilder(CONFIG)
    builder.frame(stamp_ns - 40_000_000, (0.0, 0.0, 0.9), (0.0, 0.0, 0.0, 1.0), (0.0, 0.1, 1.0),
                  commanded_thrust(MODEL.mass, MODEL.gravity, 0.0, 0.0, 0.0))
    return builder.frame(stamp_ns, (0.1, 0.2, 1.0), (0.0, 0.0, 0.3826834323650898, 0.9238795325112867),
                         (0.2, 0.3, 1.1), commanded_thrust(MODEL.mass, MODEL.gravity, 1.0, 0.0, 0.5),
                         ahead=((0.3, 0.3, 1.2), (0.4, 0.3, 1.3)))


def test_marker_kinds_are_visualization_msgs_constants():
    assert (scene.ARROW, scene.CUBE, scene.SPHERE, scene.CYLINDER, scene.LINE_STRIP, scene.LINE_LIST) == (
        Marker.ARROW, Marker.CUBE, Marker.SPHERE, Marker.CYLINDER, Marker.LINE_STRIP, Marker.LINE_LIST)


def test_marker_array_holds_the_frame_and_survives_serialization():
    frame = _frame()
    msg = markers.marker_array(frame)
    back = deserialize_message(serialize_message(msg), MarkerArray)
    assert len(back.markers) == len(frame.markers)
    for marker, spec in zip(back.markers, frame.markers):
        assert (marker.ns, marker.id, marker.type, marker.action) == (spec.namespace, spec.id, spec.kind, Marker.ADD)
        assert marker.header.frame_id == spec.frame_id
        assert marker.header.stamp.sec * 1_000_000_000 + marker.header.stamp.nanosec == frame.stamp_ns
        assert (marker.pose.position.x, marker.pose.position.y, marker.pose.position.z) == spec.position
        assert (marker.scale.x, marker.scale.y, marker.scale.z) == spec.scale
        assert [(p.x, p.y, p.z) for p in marker.points] == list(spec.points)
    # Refilled in place: the same message object, the new frame's numbers.
    later = markers.marker_array(_frame(2_000_000_000), out=msg)
    assert later is msg and later.markers[0].header.stamp.sec == 2


def _padding(frame) -> set[int]:
    """The padding bytes of the frame's serialized MarkerArray: those that differ when rclpy serializes the
    message into buffers that held other bytes before (rclpy does not clear padding)."""
    ours = markers.marker_array_cdr(frame)
    return {i for i, byte in enumerate(ours) if byte == 0}


def test_the_written_cdr_is_rclpys_serialization_but_for_padding():
    for frame in (_frame(), scene.Frame(5, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), ())):
        ours, theirs = markers.marker_array_cdr(frame), serialize_message(markers.marker_array(frame))
        assert len(ours) == len(theirs)
        differ = [i for i, (a, b) in enumerate(zip(ours, theirs)) if a != b]
        assert set(differ) <= _padding(frame), differ  # only where we wrote a zero: padding
        # rclpy reads both as the same message (float32 colours rounded alike).
        assert deserialize_message(ours, MarkerArray) == deserialize_message(theirs, MarkerArray)
    assert markers.marker_array_cdr(_frame()) == markers.marker_array_cdr(_frame())  # ours is deterministic


def test_transform_is_world_to_base_link_at_the_frame():
    frame = _frame()
    msg = markers.transform_stamped(frame)
    assert (msg.header.frame_id, msg.child_frame_id) == ("world", "base_link")
    assert (msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z) == (0.1, 0.2, 1.0)
    r = msg.transform.rotation
    assert (r.x, r.y, r.z, r.w) == frame.rotation
    assert cdr.stamp_ns(serialize_message(msg), "geometry_msgs/msg/TransformStamped") == frame.stamp_ns


def test_the_stamp_of_a_marker_array_is_its_first_markers():
    """A MarkerArray starts with its sequence count, not a Header: the recorder and the bridge read its
    stamp from the first marker (quad_common.cdr), and refuse an empty one."""
    data = serialize_message(markers.marker_array(_frame(7_000_000_005)))
    assert cdr.stamp_ns(data, SCENE.type_name) == 7_000_000_005
    assert cdr.stamp_ns(data) != 7_000_000_005  # read as a header-first type, the count is taken for seconds
    with pytest.raises(cdr.CdrError, match="without elements"):
        cdr.stamp_ns(serialize_message(MarkerArray()) + bytes(8), SCENE.type_name)
    with pytest.raises(cdr.CdrError, match="too short"):
        cdr.stamp_ns(serialize_message(MarkerArray()), SCENE.type_name)


def test_schema_text_is_the_bags(tmp_path):
    """What the bridge advertises as each topic's ros2msg schema is, byte for byte, what the recorder's bag
    stores in its MCAP schema records (one typestore, quad_common.schemas)."""
    from mcap.reader import make_reader

    from quad_recording.bag import BagWriter

    with BagWriter(tmp_path / "bag") as writer:
        for topic in ALL_TOPICS:
            writer.add_topic(topic.name)
    with open(next((tmp_path / "bag").glob("*.mcap")), "rb") as f:
        summary = make_reader(f).get_summary()
    stored = {s.name: s for s in summary.schemas.values()}
    for topic in ALL_TOPICS:
        schema = stored[topic.type_name]
        assert schema.encoding == "ros2msg"
        assert schema.data == message_definition(topic.type_name).encode(), topic.name
    text = message_definition("visualization_msgs/msg/MarkerArray")
    assert text.startswith("visualization_msgs/Marker[] markers\n")
    assert "\nMSG: geometry_msgs/Point\n" in text and "\nMSG: std_msgs/Header\n" in text
