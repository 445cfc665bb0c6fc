"""The graph's messages read straight from their serialized (CDR) bytes.

Why: a subscription that hands Python a message object pays rclpy's C-to-Python conversion, which
builds every nested message and array of it: measured 55 us for an Odometry (a dozen objects and two
36-element covariance arrays) and 116 us for a five-point MultiDOFJointTrajectory, against a 2 ms tick
shared by seven processes on two cores. A node subscribes with ``raw=True`` instead and takes the few
numbers its law needs from the bytes with one ``struct`` call per block: a few microseconds. The values
are the same IEEE doubles the publisher wrote, so the graph stays bit-identical to the oracle.

Layout (OMG DDS-XTypes 1.3, 7.4.3 "extended CDR"; what rmw_fastrtps writes): a 4-byte encapsulation
header (``00 01`` = plain CDR little endian), then the members in declaration order, each primitive
aligned to its size relative to the end of that header. A string is a uint32 length (counting the
terminating NUL) and its bytes; a sequence is a uint32 count and its elements. XCDR2 (``00 06`` /
``00 07``) caps alignment at 4 bytes; the big-endian forms (``00 00``, ``00 06``) are read as well, since
rosbags and other writers produce them.

Each decoder returns ``(stamp_ns, values)``, the values flat and in the order of the message's field
table in ``quad_common.validation`` (so they are checked as they are); anything malformed raises
:class:`CdrError` naming what is wrong, so a node can reject the message instead of crashing.
"""

from __future__ import annotations

import struct

NS = 1_000_000_000

# encapsulation id (second byte; the first is 0) -> (little endian, largest alignment)
_ENCAPSULATIONS = {0x00: (False, 8), 0x01: (True, 8), 0x06: (False, 4), 0x07: (True, 4)}


class CdrError(ValueError):
    """Bytes that are not a well-formed serialized message of the expected type."""


class _Reader:
    """A cursor over one serialized message (alignment counted from the end of the 4-byte header)."""

    __slots__ = ("data", "pos", "max_align", "_prefix")

    _structs: dict[str, struct.Struct] = {}

    def __init__(self, data, type_name: str):
        if len(data) < 4 or data[0] != 0 or data[1] not in _ENCAPSULATIONS:
            head = bytes(data[:2]).hex() or "nothing"
            raise CdrError(f"{type_name}: not plain CDR (encapsulation {head}, {len(data)} bytes)")
        little, self.max_align = _ENCAPSULATIONS[data[1]]
        self._prefix = "<" if little else ">"
        self.data = data
        self.pos = 4

    def _unpack(self, fmt: str, size: int, align: int):
        align = min(align, self.max_align)
        misalign = (self.pos - 4) % align
        if misalign:
            self.pos += align - misalign
        key = self._prefix + fmt
        s = self._structs.get(key)
        if s is None:
            s = self._structs[key] = struct.Struct(key)
        try:
            values = s.unpack_from(self.data, self.pos)
        except struct.error:
            raise CdrError(f"message ends at byte {len(self.data)}, inside a field at byte {self.pos}") from None
        self.pos += size
        return values

    def doubles(self, n: int) -> tuple[float, ...]:
        if n == 0:
            return ()  # an empty sequence has no elements to align
        return self._unpack(f"{n}d", 8 * n, 8)

    def count(self) -> int:
        """A string length or sequence count, checked against what is left of the message."""
        (n,) = self._unpack("I", 4, 4)
        if n > len(self.data) - self.pos:
            raise CdrError(f"length {n} at byte {self.pos - 4} runs past the end of the message "
                           f"({len(self.data)} bytes)")
        return n

    def skip_string(self) -> None:
        n = self.count()  # not `self.pos += self.count()`: that adds to the position before the count
        self.pos += n

    def stamp(self) -> int:
        """A builtin_interfaces/Time, in nanoseconds (the first member of every std_msgs/Header)."""
        sec, nanosec = self._unpack("iI", 8, 4)
        if nanosec >= NS:
            raise CdrError(f"stamp nanoseconds {nanosec} out of range")
        return sec * NS + nanosec


_STAMP = {True: struct.Struct("<iI"), False: struct.Struct(">iI")}
_COUNT = {True: struct.Struct("<I"), False: struct.Struct(">I")}
#: Types of quad_common.topics whose first member is not a Header or a Time: their stamp is the first
#: element's header stamp, after the sequence count (4 bytes, so the Time that follows needs no padding).
STAMP_IN_FIRST_ELEMENT = frozenset({"visualization_msgs/msg/MarkerArray"})


def stamp_ns(data, type_name: str | None = None) -> int:
    """The header stamp of a message of ``type_name`` (of every type of ``quad_common.topics``: a Header or a
    Time first, or for :data:`STAMP_IN_FIRST_ELEMENT` its first element's), in nanoseconds. A negative
    stamp is refused: it cannot be a log time; so is a MarkerArray without markers: it has none.
    (The recorder calls this for every message: hence a direct path, not a :class:`_Reader`.)"""
    offset = 8 if type_name in STAMP_IN_FIRST_ELEMENT else 4
    encapsulation = _ENCAPSULATIONS.get(data[1]) if len(data) >= offset + 8 and data[0] == 0 else None
    if encapsulation is None:
        _Reader(data, "stamped message")  # raises, naming the encapsulation
        raise CdrError(f"stamped message of {len(data)} bytes is too short for a stamp")
    if offset == 8 and _COUNT[encapsulation[0]].unpack_from(data, 4)[0] == 0:
        raise CdrError(f"{type_name} without elements carries no stamp")
    sec, nanosec = _STAMP[encapsulation[0]].unpack_from(data, offset)
    if sec < 0 or nanosec >= NS:
        raise CdrError(f"stamp {sec} s {nanosec} ns is not a valid log time")
    return sec * NS + nanosec


def odometry(data) -> tuple[int, tuple[float, ...]]:
    """nav_msgs/Odometry: the 13 values pose.pose.position (3), pose.pose.orientation (x, y, z, w),
    twist.twist.linear (3), twist.twist.angular (3); the covariances are skipped."""
    r = _Reader(data, "nav_msgs/msg/Odometry")
    ns = r.stamp()
    r.skip_string()  # header.frame_id
    r.skip_string()  # child_frame_id
    v = r.doubles(7 + 36 + 6 + 36)  # pose.pose, pose.covariance, twist.twist, twist.covariance (read
    # to its end, so a message cut short is refused rather than half used)
    return ns, v[0:7] + v[43:49]


def vector3_stamped(data) -> tuple[int, tuple[float, float, float]]:
    """geometry_msgs/Vector3Stamped: vector (x, y, z)."""
    r = _Reader(data, "geometry_msgs/msg/Vector3Stamped")
    ns = r.stamp()
    r.skip_string()
    return ns, r.doubles(3)


def accel_stamped(data) -> tuple[int, tuple[float, float, float]]:
    """geometry_msgs/AccelStamped: accel.linear (x, y, z), what the graph's virtual commands use (the
    angular part is read, so a short message is refused, and dropped)."""
    r = _Reader(data, "geometry_msgs/msg/AccelStamped")
    ns = r.stamp()
    r.skip_string()
    return ns, r.doubles(6)[:3]


def wrench_stamped(data) -> tuple[int, tuple[float, ...]]:
    """geometry_msgs/WrenchStamped: wrench.force (x, y, z), wrench.torque (x, y, z)."""
    r = _Reader(data, "geometry_msgs/msg/WrenchStamped")
    ns = r.stamp()
    r.skip_string()
    return ns, r.doubles(6)


def reference_points(data) -> tuple[int, list[tuple[float, ...]]]:
    """trajectory_msgs/MultiDOFJointTrajectory as :func:`quad_common.messages.reference_msg` writes it:
    per point the 15 values transforms[0].translation (3), transforms[0].rotation (x, y, z, w),
    velocities[0].linear (3), velocities[0].angular.z, accelerations[0].linear (3),
    accelerations[0].angular.z (what ``messages.reference_point`` reads; turn them into a
    ReferenceSample with :func:`quad_common.frames.reference_from_values`). A point without a transform,
    velocity or acceleration is refused."""
    r = _Reader(data, "trajectory_msgs/msg/MultiDOFJointTrajectory")
    ns = r.stamp()
    r.skip_string()  # header.frame_id
    for _ in range(r.count()):  # joint_names
        r.skip_string()
    points = []
    for j in range(r.count()):
        n = r.count()
        if n == 0:
            raise CdrError(f"reference point {j} has no transform")
        t = r.doubles(7 * n)[:7]  # translation, rotation (x, y, z, w)
        n = r.count()
        if n == 0:
            raise CdrError(f"reference point {j} has no velocity")
        vel = r.doubles(6 * n)  # linear, angular
        n = r.count()
        if n == 0:
            raise CdrError(f"reference point {j} has no acceleration")
        acc = r.doubles(6 * n)
        r._unpack("iI", 8, 4)  # time_from_start: the point's tick comes from its index
        points.append(t + vel[0:3] + vel[5:6] + acc[0:3] + acc[5:6])
    return ns, points


class Writer:
    """Plain CDR, little endian (encapsulation ``00 01``, what rmw_fastrtps writes): the mirror of the reader,
    for a node that builds a large message straight into bytes instead of into rclpy objects (quad_viz's
    scene: about 30 times faster than filling and serializing a MarkerArray of 500 points). Alignment
    follows the same rule, relative to the end of the 4-byte header."""

    __slots__ = ("buf",)

    _structs: dict[str, struct.Struct] = {}
    _padding = tuple(bytes(n) for n in range(8))

    def __init__(self):
        self.buf = bytearray(b"\x00\x01\x00\x00")

    def pack(self, fmt: str, align: int, *values) -> None:
        pad = -(len(self.buf) - 4) % align
        if pad:
            self.buf += self._padding[pad]
        s = self._structs.get(fmt)
        if s is None:
            s = self._structs[fmt] = struct.Struct("<" + fmt)
        self.buf += s.pack(*values)

    def raw(self, data: bytes) -> None:
        """Bytes written before (a constant run of fields), placed where they were written: the caller
        keeps the alignment they were written at."""
        self.buf += data

    def doubles(self, values) -> None:
        if values:
            self.pack(f"{len(values)}d", 8, *values)

    def count(self, n: int) -> None:
        """A sequence count (the elements follow, each aligned as its first member)."""
        self.pack("I", 4, n)

    def string(self, text: str) -> None:
        data = text.encode()
        self.pack("I", 4, len(data) + 1)
        self.buf += data + b"\x00"

    def stamp(self, ns: int) -> None:
        """A builtin_interfaces/Time (or Duration) of ``ns`` nanoseconds."""
        self.pack("iI", 4, ns // NS, ns % NS)

    def data(self) -> bytes:
        return bytes(self.buf)


def joint_state(data) -> tuple[int, tuple[float, ...]]:
    """sensor_msgs/JointState as the plant's rotor telemetry: the velocities of exactly four joints
    (quad_common.validation.ROTOR_COUNT); names, positions and efforts are skipped."""
    from quad_common.validation import ROTOR_COUNT

    r = _Reader(data, "sensor_msgs/msg/JointState")
    ns = r.stamp()
    r.skip_string()  # header.frame_id
    for _ in range(r.count()):  # name
        r.skip_string()
    r.doubles(r.count())  # position
    n = r.count()
    if n != ROTOR_COUNT:
        raise CdrError(f"rotor telemetry has {n} velocities, expected {ROTOR_COUNT}")
    velocities = r.doubles(n)
    r.doubles(r.count())  # effort (read, so a message cut short is refused)
    return ns, velocities


class Encoder:
    """A message serialized once by rclpy, then restamped and refilled in its bytes for every publish.

    Why: rclpy's conversion of a message object to C costs 15 us per Odometry and 12 us per JointState
    (measured, no subscriber), against 3-4 us for publishing ready bytes (rclpy's ``publish`` takes
    ``bytes``). ``template`` is a message object with every constant field set (frame ids, covariances);
    ``paths`` are the float fields that change, in the order :meth:`encode` takes their values (the
    order of the topic's field table in quad_common.validation, the decoders' order). Their offsets are
    found by serializing the template with a distinct sentinel in each, so the bytes are those rclpy
    would write for the same values, bit for bit (a test checks it)."""

    __slots__ = ("template", "runs", "_stamp", "_prefix")

    _SENTINEL = 1.2345678901234567e-7

    def __init__(self, template, paths=()):
        from rclpy.serialization import serialize_message

        for i, path in enumerate(paths):
            set_field(template, path, self._SENTINEL * (i + 2))
        data = serialize_message(template)
        little = _Reader(data, type(template).__name__)._prefix == "<"
        self._prefix = "<" if little else ">"
        # rmw pads the serialized buffer to whole 8-byte words; DDS sends (and readers check) the exact size.
        self.template = bytes(data[:serialized_size(template)])
        offsets = []
        for i, path in enumerate(paths):
            needle = struct.pack(self._prefix + "d", self._SENTINEL * (i + 2))
            at = self.template.find(needle)
            if at < 0 or self.template.find(needle, at + 1) >= 0:
                raise CdrError(f"{type(template).__name__}.{path}: not found once in the serialized template")
            offsets.append(at)
        # Runs of consecutive doubles: (byte offset, first value index, count), one pack_into each.
        self.runs: list[tuple[int, int, struct.Struct]] = []
        start = 0
        for i in range(1, len(offsets) + 1):
            if i == len(offsets) or offsets[i] != offsets[i - 1] + 8:
                self.runs.append((offsets[start], start, struct.Struct(f"{self._prefix}{i - start}d")))
                start = i
        self._stamp = struct.Struct(self._prefix + "iI")

    def encode(self, stamp_ns: int, values=()) -> bytes:
        buf = bytearray(self.template)
        self._stamp.pack_into(buf, 4, *divmod(stamp_ns, NS))
        for offset, first, block in self.runs:
            block.pack_into(buf, offset, *values[first:first + block.size // 8])
        return bytes(buf)


_PRIMITIVE_SIZES = {"boolean": 1, "octet": 1, "uint8": 1, "int8": 1, "char": 1, "byte": 1, "int16": 2, "uint16": 2,
                    "int32": 4, "uint32": 4, "float": 4, "int64": 8, "uint64": 8, "double": 8}


def serialized_size(msg) -> int:
    """The exact CDR size of a message object, 4-byte encapsulation header included (plain CDR: every
    primitive aligned to its size, at most 8, from the end of the header)."""

    def walk(value, type_name: str, pos: int) -> int:
        if type_name.startswith("sequence<"):
            inner = type_name[len("sequence<"):-1].split(",")[0]
            pos = _aligned(pos, 4) + 4
            for item in value:
                pos = walk(item, inner, pos)
            return pos
        if type_name.endswith("]"):
            inner, _, count = type_name[:-1].rpartition("[")
            for item in list(value)[:int(count)]:
                pos = walk(item, inner, pos)
            return pos
        if type_name == "string":
            return _aligned(pos, 4) + 4 + len(value.encode()) + 1
        if type_name in _PRIMITIVE_SIZES:
            size = _PRIMITIVE_SIZES[type_name]
            return _aligned(pos, size) + size
        for name, field_type in value.get_fields_and_field_types().items():  # a nested message
            pos = walk(getattr(value, name), field_type, pos)
        return pos

    return 4 + walk(msg, "", 0)  # the top level is a message too


def _aligned(pos: int, size: int) -> int:
    size = min(size, 8)
    return pos + (-pos % size)


def set_field(msg, path: str, value: float) -> None:
    """Set the field at a dotted path of a message object (``a.b[i].c``, ``velocity[2]``)."""
    *parents, leaf = path.split(".")
    for part in parents:
        if part.endswith("]"):
            name, index = part[:-1].split("[")
            msg = getattr(msg, name)[int(index)]
        else:
            msg = getattr(msg, part)
    if leaf.endswith("]"):
        name, index = leaf[:-1].split("[")
        values = list(getattr(msg, name))
        values[int(index)] = value
        setattr(msg, name, values)
    else:
        setattr(msg, leaf, value)


#: ROS type name -> decoder: the input types of the graph's nodes (quad_common.input_checks subscribes to
#: these raw and decodes them here).
DECODERS = {
    "nav_msgs/msg/Odometry": odometry,
    "geometry_msgs/msg/Vector3Stamped": vector3_stamped,
    "geometry_msgs/msg/AccelStamped": accel_stamped,
    "geometry_msgs/msg/WrenchStamped": wrench_stamped,
    "trajectory_msgs/msg/MultiDOFJointTrajectory": reference_points,
    "sensor_msgs/msg/JointState": joint_state,
}
