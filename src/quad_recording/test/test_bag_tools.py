"""quad bag info | export | recover and quad plot: against independent readers, the signal log, a
SIGKILLed recorder, and bad inputs."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import struct
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

import quad_bringup
import quad_common
import quad_recording
from quad_bringup.dds import allocate_domain_id, graph_environment
from quad_bringup.launcher import ProcessGroup
from quad_cli import bag_cli
from quad_common.metrics import SIGNALS
from quad_common.params import read_parameter_file
from quad_common.shared_params import model_from_params, timing_from_params
from quad_common.topics import QosSpec
from quad_recording.bag import BagWriter
from quad_recording.bag_export import export
from quad_recording.bag_info import bag_info, format_info
from quad_recording.bag_recover import recover
from quad_recording.bag_signals import signal_log
from quad_recording.bag_tools import BagError, resolve_bag
from quad_recording.recorder_node import wait_until_ready
from quad_studies.plots import FIGURES, plot_overlay, plot_run

DURATION = 0.6
TICKS = round(DURATION * 500)


# -- fixtures ----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def run_dir(record_graph_run) -> Path:
    """One small graph run for the whole module (about 7 s of start-up, 0.6 s of flight)."""
    return record_graph_run(DURATION)


@pytest.fixture(scope="module")
def expected_log(run_dir) -> dict:
    plant = read_parameter_file(run_dir / "params.yaml")["plant"]
    # As metrics.json (graph_run): the ticks the plant ran, not a final command it never applied.
    return signal_log(run_dir / "bag", timing_from_params(plant), model_from_params(plant).arm_length, ticks=TICKS)


def _clock_cdr(k: int) -> bytes:
    """A rosgraph_msgs/Clock of k ms as CDR (little endian), no rclpy needed."""
    return b"\x00\x01\x00\x00" + struct.pack("<iI", *divmod(k * 1_000_000, 1_000_000_000))


def _header_cdr(k: int) -> bytes:
    """A std_msgs/Header stamped k ms with an empty frame_id."""
    return _clock_cdr(k) + struct.pack("<I", 1) + b"\x00"


@pytest.fixture()
def small_bag(tmp_path) -> Path:
    """A bag of /clock only, in several chunks (no DDS)."""
    path = tmp_path / "small"
    with BagWriter(path, chunk_bytes=2048) as writer:
        writer.add_topic("/clock")
        for k in range(500):
            writer.write_stamped("/clock", _clock_cdr(k))
    return path


# -- info against independent readers ----------------------------------------------------------------


def _mcap_reader_view(mcap_path: Path) -> dict:
    """What the mcap library says: summary statistics, and a full decode of every message."""
    with open(mcap_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        stats = summary.statistics
        per_topic, types, encodings = {}, {}, {}
        for cid, channel in summary.channels.items():
            per_topic[channel.topic] = per_topic.get(channel.topic, 0) + stats.channel_message_counts.get(cid, 0)
            types[channel.topic] = summary.schemas[channel.schema_id].name
            encodings[channel.topic] = channel.message_encoding
        scanned, times = {}, []
        for _schema, channel, message, _decoded in reader.iter_decoded_messages():
            scanned[channel.topic] = scanned.get(channel.topic, 0) + 1
            times.append(message.log_time)
    return {"count": stats.message_count, "start": stats.message_start_time, "end": stats.message_end_time,
            "per_topic": per_topic, "types": types, "encodings": encodings, "scanned": scanned,
            "scan_start": min(times), "scan_end": max(times), "scan_count": len(times)}


def _rosbags_view(path: Path) -> dict:
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        topics = {}
        for c in reader.connections:
            topics[c.topic] = (c.msgtype, c.msgcount, c.ext.serialization_format, c.digest)
        # rosbags' end_time is one past the last message; rosbag2's duration is last - first.
        return {"count": reader.message_count, "start": reader.start_time, "end": reader.end_time - 1,
                "duration": reader.duration - 1, "topics": topics}


def _check_info_against_readers(info: dict, mcap_path: Path, rosbags_path: Path, hashes: bool = True) -> None:
    m = _mcap_reader_view(mcap_path)
    r = _rosbags_view(rosbags_path)
    assert info["message_count"] == m["count"] == m["scan_count"] == r["count"]
    assert info["start_ns"] == m["start"] == m["scan_start"] == r["start"]
    assert info["end_ns"] == m["end"] == m["scan_end"] == r["end"]
    assert info["duration_ns"] == m["end"] - m["start"] == r["duration"]
    topics = {t["name"]: t for t in info["topics"]}
    assert set(topics) == set(m["per_topic"]) == set(r["topics"])
    for name, t in topics.items():
        msgtype, count, fmt, digest = r["topics"][name]
        assert t["count"] == m["per_topic"][name] == m["scanned"].get(name, 0) == count, name
        assert t["type"] == m["types"][name] == msgtype, name
        assert t["serialization_format"] == m["encodings"][name] == fmt == "cdr", name
        if hashes:  # rosbags reports none for a bare MCAP file
            assert t["type_description_hash"] == digest and digest.startswith("RIHS01_"), name
    assert info["size_bytes"] == mcap_path.stat().st_size
    assert info["warnings"] == []


@pytest.mark.graph
def test_info_matches_mcap_and_rosbags_readers(run_dir):
    info = bag_info(run_dir)
    _check_info_against_readers(info, run_dir / "bag" / "bag.mcap", run_dir / "bag")
    assert info["source"] == "metadata.yaml"
    assert info["start_ns"] == 0 and info["end_ns"] == TICKS * 2_000_000  # odometry of ticks 0..N
    # The same bag named by its directory, its metadata.yaml or its .mcap file.
    for other in (run_dir / "bag", run_dir / "bag" / "metadata.yaml", run_dir / "bag" / "bag.mcap"):
        again = bag_info(other)
        assert {k: again[k] for k in ("message_count", "start_ns", "end_ns", "topics")} == \
            {k: info[k] for k in ("message_count", "start_ns", "end_ns", "topics")}


@pytest.mark.graph
def test_info_of_a_bare_mcap_reads_its_summary(run_dir, tmp_path):
    bare = tmp_path / "copy.mcap"
    shutil.copyfile(run_dir / "bag" / "bag.mcap", bare)
    info = bag_info(bare)
    assert info["source"] == "mcap summary" and info["run"] is None
    _check_info_against_readers(info, bare, bare, hashes=False)
    assert info["topics"] == bag_info(run_dir)["topics"]


@pytest.mark.graph
def test_info_reports_the_run(run_dir):
    info = bag_info(run_dir)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    run = info["run"]
    assert run["scenario"] == "paper" and run["exit_status"] == "completed"
    assert run["ticks"] == TICKS and run["messages_lost"] == 0
    assert "ADIFTSMC" in run["scheme"] and "NFTSMC" in run["scheme"] and "FDO" in run["scheme"]
    assert run["rmse"] == {axis: m["rmse"] for axis, m in metrics["tracking"].items()}
    text = format_info(info)
    for expected in ("Files:             bag.mcap", f"Messages:          {info['message_count']}",
                     f"Duration:          0.{TICKS * 2:03d}000000s",
                     "Topic: /quad/odom | Type: nav_msgs/msg/Odometry | Count: "
                     f"{TICKS + 1} | Serialization Format: cdr",
                     "Scenario:          paper", "Exit status:       completed"):
        assert expected in text, expected


# -- export against the signal log -------------------------------------------------------------------

@pytest.mark.graph
def test_export_npz_holds_the_signal_log_and_raw_topics(run_dir, expected_log, tmp_path):
    report = export(run_dir, tmp_path / "run.npz", "npz")
    assert report["ticks"] == TICKS and report["warnings"] == []
    with np.load(tmp_path / "run.npz", allow_pickle=False) as data:
        for name in SIGNALS:
            assert np.array_equal(data[name], expected_log[name]), name
        meta = json.loads(str(data["meta"]))
        assert meta["inner_rate_hz"] == 500.0 and meta["arm_length_m"] == 0.25
        assert meta["parameters_from"].endswith("params.yaml")
        odom_x = data["raw/quad/odom/pose.pose.position.x"]
        assert data["raw/quad/odom/log_time_ns"].tolist() == [k * 2_000_000 for k in range(TICKS + 1)]
        assert np.array_equal(odom_x[:TICKS], expected_log["x"])
        assert data["raw/quad/cmd/wrench/wrench.force.z"][:TICKS].tolist() == expected_log["u1"].tolist()
        assert data["raw/quad/odom/header.stamp.nanosec"].dtype == np.int64
        counts = {t["name"]: t["count"] for t in bag_info(run_dir)["topics"]}
        assert counts["/quad/ground_truth"] == 0  # published only with sensor noise: nothing to export
        for topic, n in counts.items():
            if n:
                assert data[f"raw{topic}/log_time_ns"].size == n, topic


@pytest.mark.graph
def test_a_recording_gap_is_left_out_not_held(run_dir, expected_log, monkeypatch):
    """A lockstep bag whose recorder missed ticks 100-179 of the odometry and the attitude setpoint (as a
    stopped recorder does): holding them makes up errors; drop_unrecorded leaves exactly those ticks out
    and every other tick equals the complete log."""
    import quad_recording.bag_signals as bag_signals
    from quad_common import messages

    plant = read_parameter_file(run_dir / "params.yaml")["plant"]
    timing, arm = timing_from_params(plant), model_from_params(plant).arm_length
    gap = range(100, 180)
    complete_reader = bag_signals.read_messages
    lost_topics = ["/quad/odom", "/quad/attitude_setpoint"]

    def lossy_reader(*args, **kwargs):
        for topic, log_time, msg in complete_reader(*args, **kwargs):
            if not (topic in lost_topics and timing.tick_of_ns(messages.stamp_ns(msg.header.stamp)) in gap):
                yield topic, log_time, msg

    monkeypatch.setattr(bag_signals, "read_messages", lossy_reader)
    with pytest.raises(bag_signals.IncompleteBag, match="/quad/odom"):
        signal_log(run_dir / "bag", timing, arm, ticks=TICKS)
    held = signal_log(run_dir / "bag", timing, arm, ticks=TICKS, hold_missing=True)
    assert held["t"].size == TICKS and np.all(held["x"][gap.start:gap.stop] == expected_log["x"][gap.start - 1])
    dropped = signal_log(run_dir / "bag", timing, arm, ticks=TICKS, hold_missing=True, drop_unrecorded=True)
    kept = np.array([k not in gap for k in range(TICKS)])
    assert dropped["t"].size == TICKS - len(gap)
    for name in SIGNALS:
        assert np.array_equal(dropped[name], expected_log[name][kept], equal_nan=True), name
    # In real time the other nodes may skip a tick (the vehicle flew what they last sent): only a missing
    # state leaves a tick out.
    realtime = signal_log(run_dir / "bag", timing, arm, ticks=TICKS, hold_missing=True, drop_unrecorded=True,
                          realtime=True)
    assert np.array_equal(realtime["t"], dropped["t"])
    lost_topics.remove("/quad/odom")  # the attitude node's setpoint alone
    assert signal_log(run_dir / "bag", timing, arm, ticks=TICKS, hold_missing=True, drop_unrecorded=True,
                      realtime=True)["t"].size == TICKS
    assert signal_log(run_dir / "bag", timing, arm, ticks=TICKS, hold_missing=True,
                      drop_unrecorded=True)["t"].size == TICKS - len(gap)


@pytest.mark.graph
def test_export_csv_round_trips(run_dir, expected_log, tmp_path):
    out = tmp_path / "csv"
    report = export(run_dir, out, "csv")
    with (out / "signals.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == list(SIGNALS)
    assert len(rows) == TICKS + 1
    table = np.array(rows[1:], dtype=float)
    for i, name in enumerate(SIGNALS):
        assert np.array_equal(table[:, i], expected_log[name]), name  # repr round-trips exactly
    with (out / "topics" / "quad__cmd__wrench.csv").open() as f:
        wrench = list(csv.DictReader(f))
    counts = {t["name"]: t["count"] for t in bag_info(run_dir)["topics"]}
    assert len(wrench) == counts["/quad/cmd/wrench"] in (TICKS, TICKS + 1)  # + a final unapplied command
    assert [float(r["wrench.force.z"]) for r in wrench[:TICKS]] == expected_log["u1"].tolist()
    assert wrench[1]["log_time_ns"] == "2000000"
    assert json.loads((out / "export.json").read_text())["ticks"] == TICKS
    assert len(report["files"]) == 2 + sum(1 for t in bag_info(run_dir)["topics"] if t["count"])
    with pytest.raises(BagError, match="exists already"):
        export(run_dir, out, "csv")


@pytest.mark.graph
def test_export_of_a_bare_bag_infers_timing(run_dir, expected_log, tmp_path):
    bare = tmp_path / "elsewhere" / "bag"
    shutil.copytree(run_dir / "bag", bare)
    report = export(bare, None, "npz")
    assert report["out"] == str(tmp_path / "elsewhere" / "bag_export.npz")
    assert "inferred" in report["meta"]["parameters_from"]
    assert report["meta"]["outer_rate_hz"] == 100.0
    with np.load(report["out"]) as data:
        # Without the plant's summary a final, unapplied command (if recorded) makes one more tick.
        assert data["t"].size in (TICKS, TICKS + 1)
        for name in SIGNALS:
            assert np.array_equal(data[name][:TICKS], expected_log[name]), name


# -- recover -----------------------------------------------------------------------------------------

def _lenient_messages(mcap_path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """The mcap library's stream reader over a crashed file, until the data stops."""
    channels, out = {}, {}
    with open(mcap_path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                    out.setdefault(record.topic, [])
                elif isinstance(record, Message):
                    out[channels[record.channel_id]].append((record.log_time, bytes(record.data)))
        except EndOfFile:
            pass
    return out


def _bag_messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """Raw messages of a bag through rosbags, and the same through the mcap reader (must agree)."""
    from rosbags.rosbag2 import Reader

    by_rosbags: dict[str, list] = {}
    with Reader(bag) as reader:
        for conn, log_time, raw in reader.messages():
            by_rosbags.setdefault(conn.topic, []).append((log_time, bytes(raw)))
    by_mcap: dict[str, list] = {}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            by_mcap.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
            stamp = decoded.header.stamp if hasattr(decoded, "header") else decoded.clock
            assert stamp.sec * 1_000_000_000 + stamp.nanosec == message.log_time
    assert by_rosbags == by_mcap
    return by_rosbags


# Publishes /clock and /quad/odom stamped k ms, about 1 kHz, for N ticks without waiting for readers
# (the recorder is killed while it runs), then writes what it published as a node exit summary.
PUBLISHER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from quad_common.topics import CLOCK, ODOM, to_rclpy_qos

    n, summary = int(sys.argv[1]), sys.argv[2]
    rclpy.init()
    node = rclpy.create_node("test_publisher")
    pubs = [node.create_publisher(Clock, CLOCK.name, to_rclpy_qos(CLOCK.qos)),
            node.create_publisher(Odometry, ODOM.name, to_rclpy_qos(ODOM.qos))]
    deadline = time.monotonic() + 10
    while any(p.get_subscription_count() < 1 for p in pubs):
        if time.monotonic() > deadline:
            sys.exit("recorder never matched")
        time.sleep(0.01)
    print("matched", flush=True)
    clock, odom = Clock(), Odometry()
    odom.header.frame_id = "world"
    for k in range(n):
        sec, nsec = divmod(k * 1_000_000, 1_000_000_000)
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nsec
        odom.pose.pose.position.x = float(k)
        pubs[0].publish(clock)
        pubs[1].publish(odom)
        time.sleep(0.001)
    with open(summary, "w") as f:
        json.dump({"node": "test_publisher", "published": {"/clock": n, "/quad/odom": n}}, f)
    node.destroy_node()
    rclpy.shutdown()
""")


def _child_env(domain_id: int) -> dict[str, str]:
    env = graph_environment(domain_id)
    paths = [str(Path(quad_common.__file__).parents[1]), str(Path(quad_bringup.__file__).parents[1]),
             str(Path(quad_recording.__file__).parents[1])]
    env["PYTHONPATH"] = os.pathsep.join(paths + [p for p in [os.environ.get("PYTHONPATH")] if p])
    return env


@pytest.mark.graph
def test_recover_after_the_recorder_is_sigkilled(tmp_path):
    n = 3000
    run = tmp_path / "run"
    bag = run / "bag"
    (run / "nodes").mkdir(parents=True)
    with allocate_domain_id() as lease, ProcessGroup(tmp_path / "logs") as group:
        env = _child_env(lease.domain_id)
        # Small chunks, and no timed flush: what survives is exactly the completed chunks.
        group.start("recorder", [sys.executable, "-m", "quad_recording.recorder_node", "--ros-args",
                                 "-p", f"output_dir:={bag}", "-p", "topics:=[/clock, /quad/odom]",
                                 "-p", "chunk_bytes:=4096", "-p", "flush_period_s:=1000.0"], env=env)
        wait_until_ready(bag, timeout=15, alive=lambda: group.returncode("recorder") is None)
        group.start("publisher", [sys.executable, "-c", PUBLISHER, str(n), str(run / "nodes" / "pub.json")],
                    env=env)
        deadline = time.monotonic() + 30
        while (bag / "bag.mcap").stat().st_size < 200_000:  # a few dozen chunks: mid-run
            assert time.monotonic() < deadline, group.tail("recorder")
            assert group.returncode("publisher") is None, group.tail("publisher")
            time.sleep(0.01)
        os.killpg(group.pid("recorder"), signal.SIGKILL)
        assert group.wait("recorder", timeout=5) == -signal.SIGKILL
        assert group.wait("publisher", timeout=30) == 0, group.tail("publisher")
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagError, match="not closed"):
        resolve_bag(run)

    flushed = _lenient_messages(bag / "bag.mcap")  # what the mcap library reads before the data stops
    report = recover(bag)
    out = run / "bag_recovered"
    assert report["output"] == str(out) and not report["input_complete"]
    assert 0 < report["messages"]["/quad/odom"] < n
    assert report["total"] == sum(len(v) for v in flushed.values()) + report["salvaged_messages"]
    assert report["lost_messages"] == {t: n - c for t, c in report["messages"].items()}
    assert report["chunks"]["complete"] > 10 and report["chunks"]["corrupt"] == 0
    # Both readers open the new bag; it holds what was flushed, in order, gap-free from tick 0.
    recovered = _bag_messages(out)
    for topic, messages in recovered.items():
        assert messages[:len(flushed[topic])] == flushed[topic], topic
        assert [t for t, _ in messages] == [k * 1_000_000 for k in range(len(messages))], topic
    info = bag_info(out)
    assert info["message_count"] == report["total"]
    _check_info_against_readers(info, out / "bag_recovered.mcap", out)
    with pytest.raises(BagError, match="exists already"):
        recover(bag)


def test_recover_a_cut_file_salvages_the_partial_chunk(small_bag, tmp_path):
    good = small_bag / "small.mcap"
    with open(good, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    middle = chunks[len(chunks) // 2]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[:middle.chunk_start_offset + middle.chunk_length // 2])  # inside a chunk
    report = recover(cut, tmp_path / "out")
    assert report["chunks"]["complete"] == len(chunks) // 2
    assert report["partial_chunk"] is not None and report["salvaged_messages"] > 0
    assert report["tail_bytes"] == report["salvaged_bytes"] + report["lost_bytes"]
    assert report["lost_bytes"] < 40  # at most one cut Clock record
    assert report["lost_messages"] is None
    stamps = [t for t, _ in _bag_messages(tmp_path / "out")["/clock"]]
    assert stamps == [k * 1_000_000 for k in range(report["total"])]
    assert 0 < report["total"] < 500


def test_recover_a_complete_file_keeps_everything(small_bag, tmp_path):
    (small_bag / "metadata.yaml").unlink()  # a lost metadata.yaml: rebuild it
    report = recover(small_bag, tmp_path / "again")
    assert report["input_complete"] and report["tail_bytes"] == 0 and report["total"] == 500
    assert [t for t, _ in _bag_messages(tmp_path / "again")["/clock"]] == [k * 1_000_000 for k in range(500)]


def _mcap_library_file(path: Path, schema_name: str, schema_data: bytes, topic: str = "/clock",
                       n: int = 50) -> None:
    """An MCAP written by the mcap library (zstd chunks, CRCs): not our writer."""
    from mcap.writer import Writer

    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=256)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(schema_name, "ros2msg", schema_data)
        channel = writer.register_channel(topic, "cdr", schema)
        for k in range(n):
            writer.add_message(channel, k * 1_000_000, _clock_cdr(k), k * 1_000_000)
        writer.finish()


def test_recover_reads_zstd_chunks_of_another_writer(tmp_path):
    from rosbags.typesys import Stores, get_typestore

    msgdef = get_typestore(Stores.ROS2_JAZZY).generate_msgdef("rosgraph_msgs/msg/Clock", ros_version=2)[0]
    path = tmp_path / "other.mcap"
    _mcap_library_file(path, "rosgraph_msgs/msg/Clock", msgdef.encode())
    report = recover(path)
    assert report["output"] == str(tmp_path / "other_recovered") and report["total"] == 50
    assert report["chunks"]["complete"] > 1
    assert bag_info(report["output"])["topics"][0]["type_description_hash"].startswith("RIHS01_")


def test_recover_skips_a_corrupt_chunk(tmp_path):
    from rosbags.typesys import Stores, get_typestore

    msgdef = get_typestore(Stores.ROS2_JAZZY).generate_msgdef("rosgraph_msgs/msg/Clock", ros_version=2)[0]
    path = tmp_path / "other.mcap"
    _mcap_library_file(path, "rosgraph_msgs/msg/Clock", msgdef.encode())
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    data = bytearray(path.read_bytes())
    second = chunks[1]
    data[second.chunk_start_offset + second.chunk_length - 3] ^= 0xFF  # inside its compressed records
    path.write_bytes(bytes(data))
    report = recover(path, tmp_path / "out")
    assert report["chunks"] == {"complete": len(chunks) - 1, "corrupt": 1}
    assert f"chunk at byte {second.chunk_start_offset}" in report["corrupt"][0]
    kept = [t for t, _ in _bag_messages(tmp_path / "out")["/clock"]]
    assert 0 < len(kept) < 50 and kept == sorted(kept)


def test_recover_rejects_an_unknown_message_type(tmp_path):
    path = tmp_path / "unknown.mcap"
    _mcap_library_file(path, "foo_msgs/msg/Bar", b"", topic="/foo")
    with pytest.raises(BagError, match="message type foo_msgs/msg/Bar of topic /foo is unknown"):
        recover(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()  # nothing half-written left behind
    with pytest.raises(BagError, match="foo_msgs/msg/Bar .*unknown"):
        export(path, tmp_path / "x.npz", "npz")


def test_export_rejects_a_known_topic_with_another_type(tmp_path):
    bag = tmp_path / "wrong"
    with BagWriter(bag) as writer:
        writer.add_topic("/quad/odom", "std_msgs/msg/Header", QosSpec(durability="transient_local", depth=1))
        for k in range(5):
            writer.write_stamped("/quad/odom", _header_cdr(k))
    with pytest.raises(BagError, match="/quad/odom has type std_msgs/msg/Header, expected nav_msgs/msg/Odometry"):
        export(bag, None, "csv")


# -- bad inputs --------------------------------------------------------------------------------------

def test_bad_inputs_are_named(small_bag, tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not a bag\n")
    with pytest.raises(BagError, match="notes.txt is not a bag"):
        resolve_bag(text)
    fake = tmp_path / "fake.mcap"
    fake.write_text("hello")
    with pytest.raises(BagError, match="is not an MCAP file"):
        bag_info(fake)
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    with pytest.raises(BagError, match="is not a bag: it holds no metadata.yaml"):
        bag_info(empty)
    with pytest.raises(BagError, match="no such file"):
        bag_info(tmp_path / "missing")
    data = (small_bag / "small.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) - 100])
    with pytest.raises(BagError, match="cut.mcap is truncated or corrupt.*quad bag recover"):
        bag_info(cut)
    # The same cut file inside its bag directory (metadata.yaml intact, data not).
    (small_bag / "small.mcap").write_bytes(data[:len(data) // 3])
    with pytest.raises(BagError, match="small.mcap is truncated or corrupt"):
        export(small_bag, None, "npz")
    (small_bag / "small.mcap").unlink()
    with pytest.raises(BagError, match="small.mcap listed in metadata.yaml is missing"):
        bag_info(small_bag)
    with pytest.raises(BagError, match="not an MCAP file"):
        recover(text)
    with pytest.raises(BagError, match="no .mcap file"):
        recover(empty)


def test_export_without_the_signal_topics_warns_and_keeps_raw(small_bag, tmp_path):
    report = export(small_bag, tmp_path / "x.npz", "npz")
    assert report["ticks"] is None and "no signal log" in report["warnings"][0]
    with np.load(tmp_path / "x.npz") as data:
        assert data["raw/clock/clock.sec"].size == 500
        assert data["raw/clock/log_time_ns"][-1] == 499 * 1_000_000


def _cli(argv: list[str]) -> int:
    return bag_cli.main(argv)


def test_cli_exit_codes_and_messages(small_bag, tmp_path, capsys):
    assert _cli(["bag", "info", str(small_bag)]) == 0
    out = capsys.readouterr().out
    assert "Messages:          500" in out and "Topic: /clock | Type: rosgraph_msgs/msg/Clock | Count: 500" in out
    assert _cli(["bag", "info", "--json", str(small_bag)]) == 0
    assert json.loads(capsys.readouterr().out)["message_count"] == 500
    text = tmp_path / "notes.txt"
    text.write_text("x")
    for argv in (["bag", "info", str(text)], ["bag", "export", str(text), "--format", "csv"],
                 ["bag", "recover", str(text)], ["plot", str(text)]):
        assert _cli(argv) == 2, argv
        captured = capsys.readouterr()
        assert captured.out == "" and captured.err.startswith("quad: error: ") and "notes.txt" in captured.err
    assert _cli(["bag", "export", str(small_bag), "--format", "npz", "-o", str(tmp_path / "a.npz")]) == 0
    captured = capsys.readouterr()
    assert "wrote" in captured.out and "no signal log" in captured.err
    (small_bag / "metadata.yaml").unlink()
    assert _cli(["bag", "recover", str(small_bag), "-o", str(tmp_path / "rec")]) == 0
    assert "Topic: /clock | Recovered: 500" in capsys.readouterr().out
    assert _cli(["plot", str(tmp_path / "rec")]) == 2  # no signal topics
    assert "no signal log" in capsys.readouterr().err


# -- plots -------------------------------------------------------------------------------------------

def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def _check_pngs(paths: list[Path]) -> None:
    from matplotlib.image import imread

    assert [p.stem for p in paths] == list(FIGURES)
    for p in paths:
        width, height = _png_size(p)
        assert width >= 800 and height >= 300, p
        assert p.stat().st_size > 20_000, p
        pixels = imread(p)
        # Not blank: many distinct colours (lines, text, grid), and some of the line colour C0.
        assert np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0).shape[0] > 50, p


@pytest.mark.graph
def test_plot_run_and_overlay_write_readable_pngs(run_dir, tmp_path):
    paths = plot_run(run_dir, tmp_path / "one")
    _check_pngs(paths)
    npz = export(run_dir, tmp_path / "r.npz", "npz")["out"]
    paths = plot_overlay([run_dir, npz], tmp_path / "two", labels=["graph", "export"])
    _check_pngs(paths)
    with pytest.raises(BagError, match="1 labels for 2 runs"):
        plot_overlay([run_dir, npz], tmp_path / "three", labels=["only"])
    assert _cli(["plot", str(run_dir)]) == 0
    assert sorted(p.stem for p in (run_dir / "plots").glob("*.png")) == sorted(FIGURES)


def test_info_and_plot_take_an_in_process_run(tmp_path, capsys):
    """Issue 15, item 12: `quad plot` and `quad bag info` refused in-process runs (no signals were written)."""
    from quad_cli import cli

    assert cli.main(["run", "--in-process", "--duration", "0.3", "--runs-dir", str(tmp_path), "--run-id", "ip",
                     "--quiet"]) == 0
    run_dir = tmp_path / "ip"
    capsys.readouterr()
    assert _cli(["bag", "info", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "In-process run:" in out and "150 ticks" in out and "Exit status:       completed" in out
    assert _cli(["plot", str(run_dir)]) == 0
    assert sorted(p.name for p in (run_dir / "plots").glob("*.png")) == sorted(f"{f}.png" for f in FIGURES)
