"""A scene :class:`quad_viz.scene.Frame` as ROS messages: ``visualization_msgs/MarkerArray`` and
``geometry_msgs/TransformStamped`` (the values move into fields; the scene's arithmetic stays in scene.py).

The scene node publishes the MarkerArray as CDR bytes written directly (:func:`marker_array_cdr`): filling
rclpy's message objects (:func:`marker_array`) and serializing them took 3.6 ms for a frame of 519 points
(1.3 ms to fill, 2.3 ms to serialize; a tenth of a core at 30 frames per second), writing the bytes 0.4 ms
(both measured here at a load average of 5 on 2 cores). They are the same message: the same length and
the same bytes except padding, which this writes as zeros and rclpy leaves as it found its buffer
(test_markers.py compares them, padding masked, and deserializes them with rclpy).

As in quad_common.messages, a builder given ``out`` (the message it returned before) refills it in place.
"""

from __future__ import annotations

from geometry_msgs.msg import Point, TransformStamped
from visualization_msgs.msg import Marker, MarkerArray

from quad_common import cdr
from quad_common.messages import set_stamp
from quad_common.topics import BODY_FRAME, WORLD_FRAME
from quad_viz.scene import Frame, MarkerSpec


def _fill_marker(marker: Marker, spec: MarkerSpec, stamp_ns: int) -> None:
    set_stamp(marker.header.stamp, stamp_ns)
    marker.header.frame_id = spec.frame_id
    marker.ns, marker.id, marker.type, marker.action = spec.namespace, spec.id, spec.kind, Marker.ADD
    p, q = marker.pose.position, marker.pose.orientation
    p.x, p.y, p.z = spec.position
    q.x, q.y, q.z, q.w = spec.orientation
    s, c = marker.scale, marker.color
    s.x, s.y, s.z = spec.scale
    c.r, c.g, c.b, c.a = spec.color
    # lifetime 0: kept until the next frame replaces it (same ns and id); frame_locked false.
    marker.points = [Point(x=x, y=y, z=z) for x, y, z in spec.points]


def marker_array(frame: Frame, out: MarkerArray | None = None) -> MarkerArray:
    msg = out if out is not None and len(out.markers) == len(frame.markers) else MarkerArray(
        markers=[Marker() for _ in frame.markers])
    for marker, spec in zip(msg.markers, frame.markers):
        _fill_marker(marker, spec, frame.stamp_ns)
    return msg


def _after_points() -> bytes:
    """The fields after ``points`` as the scene leaves them (colors, texture_resource, texture, uv_coordinates,
    text, mesh_resource, mesh_file: empty; mesh_use_embedded_materials: false). None is wider than 4 bytes
    and ``points`` ends 4-aligned, so they are the same bytes after every marker."""
    w = cdr.Writer()
    w.count(0)  # colors
    w.string("")  # texture_resource
    w.stamp(0)  # texture: header (stamp, frame_id), format, data
    w.string("")
    w.string("")
    w.count(0)
    w.count(0)  # uv_coordinates
    w.string("")  # text
    w.string("")  # mesh_resource
    w.string("")  # mesh_file: filename, data
    w.count(0)
    w.pack("?", 1, False)  # mesh_use_embedded_materials
    return w.data()[4:]


_AFTER_POINTS = _after_points()


def marker_array_cdr(frame: Frame) -> bytes:
    """The MarkerArray of :func:`marker_array`, serialized: every field of visualization_msgs/Marker in
    declaration order."""
    w = cdr.Writer()
    w.count(len(frame.markers))
    for spec in frame.markers:
        w.stamp(frame.stamp_ns)  # header
        w.string(spec.frame_id)
        w.string(spec.namespace)
        w.pack("3i", 4, spec.id, spec.kind, Marker.ADD)
        w.doubles(spec.position + spec.orientation + spec.scale)  # pose, scale
        w.pack("4f", 4, *spec.color)
        w.stamp(0)  # lifetime 0: until replaced
        w.pack("?", 1, False)  # frame_locked
        w.count(len(spec.points))
        w.doubles([c for point in spec.points for c in point])
        w.raw(_AFTER_POINTS)
    return w.data()


def transform_stamped(frame: Frame, out: TransformStamped | None = None) -> TransformStamped:
    msg = TransformStamped() if out is None else out
    set_stamp(msg.header.stamp, frame.stamp_ns)
    msg.header.frame_id, msg.child_frame_id = WORLD_FRAME, BODY_FRAME
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = frame.translation
    r.x, r.y, r.z, r.w = frame.rotation
    return msg
