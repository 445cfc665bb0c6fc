"""A scene :class:`quad_viz.scene.Frame` as ROS messages: ``visualization_msgs/MarkerArray`` and
``geometry_msgs/TransformStamped`` (the values move into fields; the scene's arithmetic stays in scene.py).

As in quad_common.messages, a builder given ``out`` (the message it returned before) refills it in place:
the markers' nested messages are built once and only their numbers change from frame to frame.
"""

from __future__ import annotations

from geometry_msgs.msg import Point, TransformStamped
from visualization_msgs.msg import Marker, MarkerArray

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


def transform_stamped(frame: Frame, out: TransformStamped | None = None) -> TransformStamped:
    msg = TransformStamped() if out is None else out
    set_stamp(msg.header.stamp, frame.stamp_ns)
    msg.header.frame_id, msg.child_frame_id = WORLD_FRAME, BODY_FRAME
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = frame.translation
    r.x, r.y, r.z, r.w = frame.rotation
    return msg
