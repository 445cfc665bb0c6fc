"""BagWriter: the rosbag2/MCAP layout, independent readers, log time = stamp, and crash safety."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from quad_common.topics import BY_NAME
from quad_recording.bag import BagWriter, UndecodableMessage, read_messages, stamp_ns_from_cdr, topic_counts

N = 300
DT_NS = 1_000_000  # 1 kHz ticks


def _stamp(k: int) -> tuple[int, int]:
    return divmod(k * DT_NS, 1_000_000_000)


def _serialized(k: int) -> tuple[bytes, bytes]:
    """(Clock, Odometry) of tick k, serialized by rclpy exactly as a raw subscription delivers them."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    sec, nsec = _stamp(k)
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = sec, nsec
    odom = Odometry()
    odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nsec
    odom.header.frame_id, odom.child_frame_id = "world", "base_link"
    odom.pose.pose.position.x = float(k)
    return serialize_message(clock), serialize_message(odom)


@pytest.fixture(scope="module")
def bag_dir(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bag") / "run"
    # A small chunk size so the bag has many chunks (the chunk-boundary code paths run).
    with BagWriter(path, chunk_bytes=16 * 1024) as writer:
        writer.add_topic("/clock")
        writer.add_topic("/quad/odom")
        for k in range(N):
            clock, odom = _serialized(k)
            writer.write_stamped("/clock", clock)
            writer.write_raw("/quad/odom", stamp_ns_from_cdr(odom), odom)
        assert writer.counts == {"/clock": N, "/quad/odom": N}
    return path


def test_stamp_from_cdr_both_byte_orders():
    clock, odom = _serialized(1234)
    assert stamp_ns_from_cdr(clock) == 1234 * DT_NS
    assert stamp_ns_from_cdr(odom) == 1234 * DT_NS
    assert stamp_ns_from_cdr(memoryview(odom)) == 1234 * DT_NS
    big_endian = b"\x00\x00\x00\x00" + struct.pack(">iI", 7, 5) + b"\x00" * 8
    assert stamp_ns_from_cdr(big_endian) == 7_000_000_005
    little_endian_xcdr2 = b"\x00\x07\x00\x00" + struct.pack("<iI", 7, 5)
    assert stamp_ns_from_cdr(little_endian_xcdr2) == 7_000_000_005


@pytest.mark.parametrize("data", [
    b"\x00\x01\x00\x00\x01",                                  # too short
    b"\x00\x03\x00\x00" + struct.pack("<iI", 1, 0),           # parameter list: no fixed layout
    b"\x00\x01\x00\x00" + struct.pack("<iI", -1, 0),          # before the epoch
    b"\x00\x01\x00\x00" + struct.pack("<iI", 1, 1_000_000_000),  # nanoseconds out of range
])
def test_stamp_from_cdr_rejects(data):
    with pytest.raises(ValueError):
        stamp_ns_from_cdr(data)


def test_rosbags_reads_counts_and_log_times(bag_dir):
    assert topic_counts(bag_dir) == {"/clock": N, "/quad/odom": N}
    from rosbags.rosbag2 import Reader

    with Reader(bag_dir) as reader:  # the counts as rosbags' own reader of the metadata states them
        assert topic_counts(bag_dir) == {c.topic: c.msgcount for c in reader.connections}
    seen = {"/clock": [], "/quad/odom": []}
    for topic, log_time, msg in read_messages(bag_dir):
        stamp = msg.clock if topic == "/clock" else msg.header.stamp
        assert log_time == stamp.sec * 1_000_000_000 + stamp.nanosec
        seen[topic].append(log_time)
        if topic == "/quad/odom":
            assert msg.pose.pose.position.x == len(seen[topic]) - 1
            assert msg.header.frame_id == "world"
    expected = [k * DT_NS for k in range(N)]
    assert seen == {"/clock": expected, "/quad/odom": expected}


def test_metadata_yaml_is_rosbag2_jazzy_layout(bag_dir):
    """Version 9, as Jazzy's rosbag2 writes it (rosbag2_storage yaml.hpp and qos.cpp, jazzy branch)."""
    info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["ros_distro"] == "jazzy"
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run.mcap"]
    assert info["files"][0]["path"] == "run.mcap" and info["files"][0]["message_count"] == 2 * N
    assert info["message_count"] == 2 * N
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    assert info["duration"]["nanoseconds"] == (N - 1) * DT_NS
    assert "custom_data" in info
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert topics["/quad/odom"]["topic_metadata"]["type"] == "nav_msgs/msg/Odometry"
    assert topics["/quad/odom"]["topic_metadata"]["serialization_format"] == "cdr"
    assert topics["/quad/odom"]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert topics["/quad/odom"]["message_count"] == N
    # Version 9: the profiles a YAML list in metadata.yaml, the policies by name.
    [qos] = topics["/clock"]["topic_metadata"]["offered_qos_profiles"]
    assert qos["history"] == "keep_last" and qos["depth"] == BY_NAME["/clock"].qos.depth  # the table's offer
    assert qos["reliability"] == "reliable" and qos["durability"] == "volatile" and qos["liveliness"] == "automatic"
    assert qos["deadline"] == {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE
    # The MCAP file's own rosbag2 record says the same (rosbag2 reads it when there is no metadata.yaml).
    from quad_recording.bag_tools import read_summary

    embedded = read_summary(bag_dir / "run.mcap").rosbag2_metadata
    assert embedded["version"] == 9 and embedded["ros_distro"] == "jazzy"


def test_rosbags_reads_a_version_9_bag_back_with_its_qos(bag_dir):
    from rosbags.rosbag2 import Reader

    from quad_recording.bag import qos_from_offered
    from quad_recording.bag_tools import parse_qos_text

    with Reader(bag_dir) as reader:  # rosbags reads versions up to 9
        conn = next(c for c in reader.connections if c.topic == "/clock")
        assert conn.msgcount == N and conn.ext.offered_qos_profiles[0].depth == BY_NAME["/clock"].qos.depth
    with open(bag_dir / "run.mcap", "rb") as f:
        channel = next(c for c in make_reader(f).get_summary().channels.values() if c.topic == "/clock")
    assert qos_from_offered(parse_qos_text(channel.metadata["offered_qos_profiles"])) == BY_NAME["/clock"].qos


def test_mcap_reader_and_ros2_decoder(bag_dir):
    with open(bag_dir / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {"rosgraph_msgs/msg/Clock", "nav_msgs/msg/Odometry"}
        assert all(s.encoding == "ros2msg" for s in schemas.values())
        channels = {c.topic: c for c in summary.channels.values()}
        assert all(c.message_encoding == "cdr" for c in channels.values())
        for channel in channels.values():
            qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert qos[0]["reliability"] == "reliable"  # version 9: the policy by name
        assert summary.statistics.message_count == 2 * N
        assert len(summary.chunk_indexes) > 3  # 16 KiB chunks
        counts = {"/clock": 0, "/quad/odom": 0}
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            stamp = decoded.clock if channel.topic == "/clock" else decoded.header.stamp
            assert message.log_time == stamp.sec * 1_000_000_000 + stamp.nanosec
            assert message.publish_time == message.log_time
            counts[channel.topic] += 1
        assert counts == {"/clock": N, "/quad/odom": N}


def test_add_topic_errors(tmp_path):
    with BagWriter(tmp_path / "b") as writer:
        writer.add_topic("/quad/imu")
        with pytest.raises(ValueError, match="already added"):
            writer.add_topic("/quad/imu")
        with pytest.raises(ValueError, match="not in quad_common.topics"):
            writer.add_topic("/not/a/topic")
        # A topic outside the table works when its type and QoS are given.
        from quad_common.topics import QosSpec

        writer.add_topic("/extra", "std_msgs/msg/Header", QosSpec(durability="transient_local", depth=1))
    info = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    extra = [t for t in info["topics_with_message_count"] if t["topic_metadata"]["name"] == "/extra"][0]
    assert extra["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    with pytest.raises(Exception, match="exists"):
        BagWriter(tmp_path / "b")


def _read_leniently(mcap_path: Path) -> tuple[list[Schema], list[Channel], list[Message]]:
    """Records of a possibly truncated MCAP file, read in order until the data stops."""
    schemas, channels, messages = [], [], []
    with open(mcap_path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas.append(record)
                elif isinstance(record, Channel):
                    channels.append(record)
                elif isinstance(record, Message):
                    messages.append(record)
        except EndOfFile:
            pass  # the incomplete tail: the chunk being filled when the writer died
    return schemas, channels, messages


def test_topic_counts_refuses_a_bag_it_cannot_vouch_for(bag_dir, tmp_path):
    import shutil

    from quad_recording.mcap_files import BagError

    broken = tmp_path / "broken"
    shutil.copytree(bag_dir, broken)
    for data in broken.glob("*.mcap"):
        data.unlink()  # the metadata names a file the bag lacks
    with pytest.raises(BagError, match="lacks"):
        topic_counts(broken)
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: {files: []}\n")
    with pytest.raises(BagError, match="not rosbag2 metadata"):
        topic_counts(broken)
    (broken / "metadata.yaml").unlink()
    with pytest.raises(BagError, match="cannot be read"):
        topic_counts(broken)


def test_flush_closes_the_open_chunk(tmp_path):
    writer = BagWriter(tmp_path / "b")  # default chunk size: nothing would be written before close
    writer.add_topic("/clock")
    for k in range(10):
        writer.write_stamped("/clock", _serialized(k)[0])
    assert writer.durable_messages == 0
    writer.flush()
    assert writer.durable_messages == 10
    schemas, channels, messages = _read_leniently(writer.mcap_path)
    assert [m.log_time for m in messages] == [k * DT_NS for k in range(10)]
    writer.flush()  # nothing pending: no empty chunk
    writer.close()
    assert topic_counts(tmp_path / "b") == {"/clock": 10}


_KILLED_WRITER = textwrap.dedent("""
    import struct, sys, time
    from quad_recording.bag import BagWriter

    writer = BagWriter(sys.argv[1], chunk_bytes=4096)
    writer.add_topic("/clock")
    writer.add_topic("/quad/odom")
    k = 0
    # Until a few chunks are complete and a partial one is pending, then report and hang.
    while writer.durable_messages < 1000 or writer.total == writer.durable_messages:
        clock = b"\\x00\\x01\\x00\\x00" + struct.pack("<iI", *divmod(k * 1_000_000, 1_000_000_000))
        writer.write_stamped("/clock", clock)
        k += 1
    print(writer.durable_messages, writer.total, flush=True)
    time.sleep(60)
""")


def test_sigkill_leaves_every_completed_chunk(tmp_path):
    bag = tmp_path / "killed"
    child = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(bag)], stdout=subprocess.PIPE,
                             text=True, env=dict(os.environ))
    try:
        durable, written = map(int, child.stdout.readline().split())
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
        child.stdout.close()
    assert child.returncode == -signal.SIGKILL
    assert written > durable >= 1000
    assert not (bag / "metadata.yaml").exists()
    schemas, channels, messages = _read_leniently(bag / "killed.mcap")
    assert [s.name for s in schemas] == ["rosgraph_msgs/msg/Clock", "nav_msgs/msg/Odometry"]
    assert {c.topic for c in channels} == {"/clock", "/quad/odom"}
    # Exactly the messages of the completed chunks, in order: the partial chunk is the only loss.
    assert [m.log_time for m in messages] == [k * DT_NS for k in range(durable)]


def test_a_message_that_does_not_decode_is_named_or_counted_and_skipped(tmp_path):
    """The recorder stores what was on the bus undecoded; a reader must say which message is broken, or
    (asked to) skip and count it, never crash on it."""
    path = tmp_path / "bag"
    clock, odom = _serialized(3)
    with BagWriter(path) as writer:
        writer.add_topic("/quad/odom")
        writer.write_stamped("/quad/odom", odom)
        writer.write_stamped("/quad/odom", odom[:60])  # cut short: the stamp is intact, the rest is not
        writer.write_stamped("/quad/odom", odom)
    with pytest.raises(UndecodableMessage, match=r"/quad/odom: the message logged at 3000000 ns \(60 bytes\)"):
        list(read_messages(path))
    undecodable: dict[str, int] = {}
    assert len(list(read_messages(path, None, undecodable))) == 2
    assert undecodable == {"/quad/odom": 1}
