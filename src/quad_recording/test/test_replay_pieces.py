"""The pure pieces of ``quad replay`` and ``quad replay --check``, without DDS: reading bags (finished,
unfinished, broken), topic selection, remaps, the QoS mapping, pacing, the output comparison, and the
errors bad input gets. The DDS side is in tests/test_replay.py."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message

from quad_bringup.replay_check import CheckError, compare_outputs, node_topics, resolve_node
from quad_cli import cli
from quad_common import messages
from quad_common.topics import ACCEL_Z, CLOCK, ODOM, ODOM_OUTER, REFERENCE, UNALLOCATED_ACCEL, WRENCH, QosSpec
from quad_recording.bag import BagWriter, qos_from_offered
from quad_recording.bag_tools import BagError
from quad_recording.replay import Pacer, Player, PlayOptions, ReplayError, load_recording, parse_remaps, select_topics

TICKS = 400  # 2 ms apart: 0.8 s of odometry, enough for several 256 KiB chunks at a small chunk size


def _write_bag(path: Path, ticks: int = TICKS, chunk_bytes: int = 16 * 1024) -> list[tuple[str, int, bytes]]:
    """A bag of /clock (every 5th tick) and /quad/odom (every tick), as the recorder writes them; returns
    what it wrote, in order."""
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    written = []
    with BagWriter(path, chunk_bytes=chunk_bytes) as bag:
        bag.add_topic(CLOCK.name)
        bag.add_topic(ODOM.name)
        for k in range(ticks):
            ns = k * 2_000_000
            if k % 5 == 0:
                clock = Clock()
                clock.clock = messages.stamp(ns)
                data = serialize_message(clock)
                bag.write_raw(CLOCK.name, ns, data)
                written.append((CLOCK.name, ns, data))
            odom = Odometry()
            odom.header.stamp = messages.stamp(ns)
            odom.pose.pose.position.x = float(k)
            data = serialize_message(odom)
            bag.write_raw(ODOM.name, ns, data)
            written.append((ODOM.name, ns, data))
    return written


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "bag"
    return path, _write_bag(path)


# -- reading ---------------------------------------------------------------------------------------------

def test_a_finished_bag_is_read_whole_raw_in_log_time_order_with_its_qos(bag):
    path, written = bag
    rec = load_recording(path)
    assert rec.note is None
    assert rec.messages == written  # the CDR bytes as written, nothing re-encoded
    assert set(rec.topics) == {CLOCK.name, ODOM.name}
    assert rec.topics[ODOM.name].type_name == "nav_msgs/msg/Odometry"
    assert rec.topics[ODOM.name].count == TICKS
    assert rec.topics[ODOM.name].qos == ODOM.qos  # what the recorder stores as offered_qos_profiles


def test_an_unfinished_recording_replays_its_complete_part_and_says_so(bag, tmp_path):
    path, written = bag
    mcap = next(path.glob("*.mcap"))
    live = tmp_path / "live"
    live.mkdir()
    data = mcap.read_bytes()
    (live / mcap.name).write_bytes(data[: len(data) // 2])  # no footer, no metadata.yaml: still being written
    rec = load_recording(live)
    assert rec.note is not None and "not finished" in rec.note and "complete messages only" in rec.note
    assert 0 < len(rec.messages) < len(written)
    assert rec.messages == written[: len(rec.messages)]  # a prefix, unchanged


def test_bad_paths_get_errors_naming_the_problem(bag, tmp_path):
    path, _ = bag
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(BagError, match="not a bag"):
        load_recording(text)
    with pytest.raises(BagError, match="no such file"):
        load_recording(tmp_path / "missing")
    # A finished bag whose file was cut afterwards: metadata.yaml lists it, so it is damage, not a live recording.
    cut = tmp_path / "cut"
    shutil.copytree(path, cut)
    mcap = next(cut.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:-100])
    with pytest.raises(BagError, match="truncated or corrupt"):
        load_recording(cut)
    # An unfinished recording with nothing complete in it yet.
    early = tmp_path / "early"
    early.mkdir()
    (early / "bag.mcap").write_bytes(next(path.glob("*.mcap")).read_bytes()[:40])
    with pytest.raises(BagError, match="no complete message"):
        load_recording(early)


def test_an_unknown_message_type_is_refused_before_anything_is_published(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "custom.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        schema = w.register_schema("my_pkg/msg/Gadget", "ros2msg", b"float64 x\n")
        channel = w.register_channel("/gadget", "cdr", schema, {})
        w.add_message(channel, log_time=0, data=b"\x00\x01\x00\x00" + bytes(8), publish_time=0)
        w.finish()
    rec = load_recording(path)
    with pytest.raises(ReplayError, match="my_pkg/msg/Gadget.*not installed"):
        Player(rec, PlayOptions())


# -- choosing and pacing ---------------------------------------------------------------------------------

def test_topic_selection_and_remaps_check_names_against_the_bag(bag):
    rec = load_recording(bag[0])
    assert select_topics(rec.topics) == [CLOCK.name, ODOM.name]
    assert select_topics(rec.topics, topics=[ODOM.name]) == [ODOM.name]
    assert select_topics(rec.topics, exclude=[ODOM.name]) == [CLOCK.name]
    with pytest.raises(ReplayError, match=r"--topics: the bag has no topic /nope; its topics are: /clock, /quad/odom"):
        select_topics(rec.topics, topics=["/nope"])
    with pytest.raises(ReplayError, match="--exclude-topics: the bag has no topic /nope"):
        select_topics(rec.topics, exclude=["/nope"])
    with pytest.raises(ReplayError, match="no topic left"):
        select_topics(rec.topics, exclude=[CLOCK.name, ODOM.name])
    assert parse_remaps(["/quad/odom:=/other/odom"], rec.topics) == {ODOM.name: "/other/odom"}
    for bad, why in (("/quad/odom=/x", "expected /FROM:=/TO"), ("/nope:=/x", "no topic /nope"),
                     ("quad/odom:=/x", "expected")):
        with pytest.raises(ReplayError, match=why):
            parse_remaps([bad], rec.topics)
    with pytest.raises(ReplayError, match="remapped twice"):
        parse_remaps(["/quad/odom:=/a", "/quad/odom:=/b"], rec.topics)


@pytest.mark.parametrize("options,why", [
    (PlayOptions(rate=0.0), "--rate"), (PlayOptions(rate=math.nan), "--rate"),
    (PlayOptions(start_offset_s=-1.0), "--start-offset"), (PlayOptions(start_offset_s=5.0), "past the last"),
    (PlayOptions(clock_hz=0.0), "--clock"), (PlayOptions(topics=["/quad/imu"]), "no topic /quad/imu"),
])
def test_bad_play_options_are_refused_before_dds_starts(bag, options, why):
    with pytest.raises(ReplayError, match=why):
        Player(load_recording(bag[0]), options)


def test_start_offset_and_clock_shape_the_plan(bag):
    rec = load_recording(bag[0])
    player = Player(rec, PlayOptions(start_offset_s=0.5, clock_hz=100.0))
    assert player.chosen == [ODOM.name]  # the bag's /clock gives way to ours
    assert player.plan[0][1] == 500_000_000 and len(player.plan) == TICKS - 250


def test_pacer_schedules_at_rate_and_pause_shifts_what_remains():
    pacer = Pacer(start_ns=1_000_000_000, rate=2.0, now=100.0)
    assert pacer.due(1_000_000_000) == 100.0
    assert pacer.due(2_000_000_000) == pytest.approx(100.5)  # 1 s of log time at rate 2
    assert pacer.sim_now(100.25) == 1_500_000_000
    assert pacer.pause(100.25) and not pacer.pause(100.3)
    assert pacer.due(2_000_000_000) == math.inf and pacer.sim_now(109.0) == 1_500_000_000  # time stands still
    assert pacer.resume(110.0) and not pacer.resume(110.0)
    assert pacer.due(2_000_000_000) == pytest.approx(110.25)  # the rest of the schedule moved by the pause


def test_offered_qos_profiles_map_back_to_the_spec():
    one = [{"history": 1, "depth": 1000, "reliability": 1, "durability": 2}]
    assert qos_from_offered(one) == QosSpec("reliable", "volatile", "keep_last", 1000)
    named = [{"history": "keep_all", "depth": 0, "reliability": "best_effort", "durability": "transient_local"}]
    assert qos_from_offered(named) == QosSpec("best_effort", "transient_local", "keep_all", 1000)
    # Two publishers offering differently: what every subscriber either of them matched still matches.
    mixed = [{"history": 1, "depth": 10, "reliability": 1, "durability": 1},
             {"history": 1, "depth": 50, "reliability": 2, "durability": 2}]
    assert qos_from_offered(mixed) == QosSpec("best_effort", "volatile", "keep_last", 50)
    assert qos_from_offered(None) == qos_from_offered([]) == QosSpec()


def test_the_cli_reports_bad_replay_input_with_exit_2(bag, tmp_path, capsys):
    code = cli.main(["replay", str(bag[0]), "--topics", "/nope"])
    assert code == 2 and "the bag has no topic /nope" in capsys.readouterr().err
    code = cli.main(["replay", str(bag[0]), "--set", "altitude_controller.adiftsmc.lambda_z=1"])
    assert code == 2 and "--set only applies with --check" in capsys.readouterr().err
    code = cli.main(["replay", str(tmp_path)])
    assert code == 2 and "not a bag" in capsys.readouterr().err
    code = cli.main(["replay", str(bag[0]), "--check", "attitude", "--rate", "2", "--loop"])
    assert code == 2 and "--rate, --loop: playback options do not apply with --check" in capsys.readouterr().err


# -- the check's pure parts ------------------------------------------------------------------------------

def test_node_inputs_and_outputs_follow_the_topic_table():
    inputs, outputs = node_topics("altitude_controller")
    assert {t.name for t in inputs} == {CLOCK.name, ODOM_OUTER.name, REFERENCE.name, UNALLOCATED_ACCEL.name}
    assert [t.name for t in outputs] == [ACCEL_Z.name]
    inputs, outputs = node_topics("disturbance_observer")
    assert {t.name for t in inputs} == {CLOCK.name, ODOM.name, WRENCH.name}
    assert resolve_node("attitude") == "attitude_controller" == resolve_node("attitude_controller")
    with pytest.raises(CheckError, match="not a controller node"):
        resolve_node("plant")


def test_compare_outputs_finds_the_field_and_first_tick_of_a_divergence():
    recorded = {"/t": {k: {"a": float(k), "b": 1.0} for k in range(10)}}
    same = compare_outputs(recorded, {"/t": {k: dict(v) for k, v in recorded["/t"].items()}}, 1e-9)
    assert same.ok and same.bit_identical and same.ticks == list(range(10))
    changed = {"/t": {k: {"a": float(k) + (0.5 if k >= 4 else 1e-12), "b": 1.0} for k in range(10)}}
    result = compare_outputs(recorded, changed, 1e-9)
    assert not result.ok and not result.bit_identical
    [bad] = result.mismatched
    assert (bad.topic, bad.field, bad.first_tick, bad.first_values) == ("/t", "a", 4, (4.0, 4.5))
    assert bad.max_abs == pytest.approx(0.5)
    assert compare_outputs(recorded, changed, 1.0).ok  # within a loose tolerance
    assert compare_outputs(recorded, changed, 1e-9, until_tick=4).ok  # compared only before the cut
    partial = compare_outputs(recorded, {"/t": {k: recorded["/t"][k] for k in range(6)}}, 1e-9)
    assert not partial.ok and partial.missing["/t"] == [6, 7, 8, 9]
    nan = {"/t": {0: {"a": math.nan}}}
    assert compare_outputs(nan, {"/t": {0: {"a": math.nan}}}, 0.0).ok
    assert not compare_outputs(nan, {"/t": {0: {"a": 0.0}}}, 1e9).ok


def test_switch_records_are_read_per_node_and_tick():
    from quad_bringup.replay_check import switch_ticks

    def diag(node, message, **values):
        return serialize_message(messages.diagnostics_msg(0, node, "ok", message, values))

    records = [diag("attitude_controller", "ready"), diag("attitude_controller", "switch", tick=120, to="bsmc"),
               diag("altitude_controller", "switch", tick=7), diag("attitude_controller", "switch", tick=300)]
    assert switch_ticks(records, "attitude_controller") == {120, 300}
    assert switch_ticks(records, "altitude_controller") == {7}
    assert switch_ticks(records, "position_controller") == set()
