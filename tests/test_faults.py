"""Faults over DDS: bad messages injected into a running graph, and each kind of process killed mid-run.

Every case is one fault of the ``quad faults`` suite (quad_bringup.faults), run the way the command runs
it: a ``quad run`` process of its own (its own leased DDS domain, loopback only), the fault applied once
the plant reports simulation time ``at_s``, the verdict from the run directory it leaves behind."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest

from quad_bringup import faults
from quad_bringup.bag import topic_counts
from quad_bringup.bag_tools import recover

pytestmark = pytest.mark.graph


def run(tmp_path, name, **changes):
    fault = dataclasses.replace(faults.BY_NAME[name], **changes)
    result = faults.run_fault(fault, tmp_path)
    assert (tmp_path / name / "metrics.json").exists(), result.notes
    metrics = json.loads((tmp_path / name / "metrics.json").read_text())
    return result, metrics


def test_bad_messages_are_rejected_counted_and_never_reach_an_output(tmp_path):
    result, metrics = run(tmp_path, "bad_messages")
    assert result.status == "completed" and result.ok, (result.detail, result.notes)
    assert metrics["messages_lost"] == 0 and metrics["ticks"] == 5000
    assert result.rejected == faults.expected_rejections() == 25
    # Every subscriber of each corrupted topic rejected each injected message (quad_bringup.faults lists
    # 2 odom, 1 odom_outer, 2 reference, 1 accel_z, 1 accel_xy, 1 estimate, 2 wrench messages, and a
    # wrench whose bytes are cut short).
    assert metrics["rejected_inputs"] == {
        "plant": {"/quad/cmd/wrench": 3},
        "disturbance_observer": {"/quad/odom": 2, "/quad/cmd/wrench": 3},
        "attitude_controller": {"/quad/odom": 2, "/quad/reference": 2, "/quad/cmd/accel_z": 1,
                                "/quad/cmd/accel_xy": 1, "/quad/disturbance_estimate": 1},
        "altitude_controller": {"/quad/odom_outer": 1, "/quad/reference": 2},
        "position_controller": {"/quad/odom_outer": 1, "/quad/reference": 2},
        "reference": {"/quad/odom_outer": 1},
        "scene": {"/quad/odom_outer": 1, "/quad/cmd/accel_z": 1, "/quad/cmd/accel_xy": 1},
    }
    # Reported on /diagnostics as well: the bag holds one rejected_input warning per rejection.
    from rosbags.highlevel import AnyReader

    warnings = []
    with AnyReader([tmp_path / "bad_messages" / "bag"]) as reader:
        for conn, _, raw in reader.messages(connections=[c for c in reader.connections if c.topic == "/diagnostics"]):
            for status in reader.deserialize(raw, conn.msgtype).status:
                if status.message == "rejected_input":
                    warnings.append({kv.key: kv.value for kv in status.values})
    assert len(warnings) == 25
    assert {w["field"] for w in warnings} >= {"pose.pose.position.x", "accel.linear.z", "wrench.force.z", "points",
                                              "(message)"}
    assert any(w["reason"].startswith("malformed:") for w in warnings)
    # The recorder kept the broken bytes (it stores the bus as it was); the metrics skipped them.
    assert metrics["undecodable_messages"] == {"/quad/cmd/wrench": 1}
    assert all(w["tick"].isdigit() for w in warnings)
    # Nothing non-finite anywhere in the bag except the injected messages themselves.
    assert result.non_finite_outputs == 0
    assert metrics["failsafe"] is None
    # Kept flying: the tracking of the paper scenario, as without faults. The metrics come from the
    # bag, where the injected messages lie next to the graph's own: they must be skipped there too.
    assert "metrics_error" not in metrics
    assert metrics["tracking"]["x"]["max_abs"] < 0.1 and metrics["tracking"]["z"]["max_abs"] < 0.1


@pytest.mark.parametrize("name", ["kill_altitude_controller", "kill_disturbance_observer"])
def test_a_killed_controller_is_named_and_the_plant_runs_its_failsafe(tmp_path, name):
    result, metrics = run(tmp_path, name)
    dead = faults.BY_NAME[name].kill
    assert result.status == "node_lost", (result.detail, result.notes)
    failsafe = metrics["failsafe"]
    assert failsafe["suspect"] == dead  # for the altitude node, found through the attitude node's report
    # The entry script saw the SIGKILL, and the plant says when (simulation time of the stalled tick).
    [death] = metrics["deaths"]
    assert death["process"] == dead and death["returncode"] == -9 and death["how"] == "killed by SIGKILL"
    assert death["sim_time_s"] == failsafe["time_s"] >= faults.BY_NAME[name].at_s
    # The plant ticked on its own through both phases: hold_s + hover_s of simulation time.
    assert metrics["ticks"] == failsafe["tick"] + round((failsafe["hold_s"] + failsafe["hover_s"]) * 500)
    # Bag closed and valid; the dead node's topics are not counted, everything else arrived.
    assert result.bag_valid and metrics["messages_lost"] == 0
    assert metrics["unaccounted_publishers"] == [dead]
    assert all(code is not None for code in metrics["exit_codes"].values())


def test_a_killed_controller_of_a_real_time_run_ends_in_the_failsafe_not_in_a_crash(tmp_path):
    """Real time: nobody waits, so the vehicle flies on the stale command until the plant notices; the
    short failsafe.realtime_deadline_s (not lockstep's 2 s, which ended in tilt_limit) catches it."""
    result, metrics = run(tmp_path, "kill_attitude_realtime")
    assert result.status == "node_lost", (result.detail, result.notes)
    failsafe = metrics["failsafe"]
    assert failsafe["suspect"] == "attitude_controller"
    assert "within 0.05 s" in failsafe["detail"]
    [death] = metrics["deaths"]
    assert death["process"] == "attitude_controller" and death["how"] == "killed by SIGKILL"
    # It flew through both phases after the deadline, and the bag is whole.
    assert metrics["ticks"] >= failsafe["tick"] + round((failsafe["hold_s"] + failsafe["hover_s"]) * 250) - 1
    assert result.bag_valid and metrics["messages_lost"] == 0


def test_a_killed_plant_ends_the_run_and_the_others_exit_cleanly(tmp_path):
    result, metrics = run(tmp_path, "kill_plant")
    assert result.status == "plant_lost" and "SIGKILL" in result.detail
    [death] = metrics["deaths"]
    assert death["process"] == "plant" and death["sim_time_s"] >= faults.BY_NAME["kill_plant"].at_s
    # Nobody hangs: every other process was stopped and wrote its summary.
    others = {n: c for n, c in metrics["exit_codes"].items() if n != "plant"}
    assert others and all(code == 0 for code in others.values()), others
    nodes = {p.stem for p in (tmp_path / "kill_plant" / "nodes").glob("*.json")}
    assert nodes == {"reference", "altitude_controller", "position_controller", "disturbance_observer",
                     "attitude_controller", "scene"}
    assert result.bag_valid


def test_a_killed_recorder_leaves_a_bag_whose_completed_chunks_recover(tmp_path):
    result, metrics = run(tmp_path, "kill_recorder")
    assert result.status == "recorder_lost" and result.bag_valid, result.notes
    assert metrics["messages_lost"] is None  # not countable from the broken bag: recover counts
    report = recover(tmp_path / "kill_recorder" / "bag", tmp_path / "again")
    assert not report["corrupt"] and report["lost_bytes"] == 0
    # The loss bound: the recorder loses only its open chunk (<= chunk_bytes, flushed every second) and
    # what was published after it died. Everything older is there: per topic, the recovered messages
    # are the first ones the publisher sent, without a gap (one odometry per tick from tick 0).
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "again"]) as reader:
        odom = [t for c, t, _ in reader.messages(connections=[c for c in reader.connections
                                                                if c.topic == "/quad/odom"])]
    assert odom == [round(k * 1e9 / 500) for k in range(len(odom))]
    lost = sum(report["lost_messages"].values())
    assert lost == result.messages_lost > 0


def test_a_recorder_killed_after_a_quiet_flush_period_loses_nothing_that_was_published_before(tmp_path):
    """The time part of the loss bound: the recorder flushes its open chunk every flush_period_s (1 s), so
    once the graph has been quiet that long (plant stopped with SIGSTOP, every node waiting) a SIGKILL
    loses no message. Every data message the surviving nodes published, and every state the plant
    published (as its subscribers counted it), is in the recovered bag."""
    result, _ = run(tmp_path, "kill_recorder_quiet")
    assert result.status == "recorder_lost", result.notes
    run_dir = tmp_path / "kill_recorder_quiet"
    report = recover(run_dir / "bag", tmp_path / "again")
    assert not report["corrupt"] and report["lost_bytes"] == 0
    recovered = topic_counts(tmp_path / "again")
    summaries = {p.stem: json.loads(p.read_text()) for p in (run_dir / "nodes").glob("*.json")}
    assert "plant" not in summaries  # stopped, then killed when quad run stopped the graph
    checked = 0
    for node, summary in summaries.items():
        for topic, count in summary["published"].items():
            if topic != "/diagnostics":  # stall reports come during the quiet period itself
                assert recovered.get(topic, 0) == count, (node, topic)
                checked += 1
    # The plant's states, as its subscribers received them: all of them were published before the stop.
    assert recovered["/quad/odom"] == summaries["disturbance_observer"]["received"]["/quad/odom"] > 100
    assert recovered["/quad/odom_outer"] == summaries["reference"]["received"]["/quad/odom_outer"]
    assert checked >= 5


def test_a_full_disk_ends_the_run_with_the_reason_and_leaves_earlier_runs_untouched(tmp_path):
    earlier = tmp_path / "earlier"
    (earlier / "bag").mkdir(parents=True)
    (earlier / "metrics.json").write_text('{"exit_status": "completed"}\n')
    (earlier / "bag" / "bag.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(1000))

    def digest():
        return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(earlier.rglob("*")) if p.is_file()}

    before = digest()
    result, metrics = run(tmp_path, "disk_full")
    assert result.status == "recorder_failed"
    assert "File too large" in metrics["detail"]
    recorder = json.loads((tmp_path / "disk_full" / "recorder.json").read_text())
    assert recorder["clean"] is False and "Errno 27" in recorder["error"]
    assert result.bag_valid  # the chunks written before the limit recover
    assert digest() == before
    assert np.isfinite(metrics["wall_time_s"])
