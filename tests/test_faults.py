"""Faults over DDS, through the suite itself: one run of a subset of ``quad faults`` (quad_bringup.faults,
two at a time, the real-time one alone), each fault a ``quad run`` process of its own (its own leased
DDS domain and partition, loopback only), judged as the command judges it (expected status, expected
findings and no other, a valid bag without a non-finite value outside the injected messages, the suspect,
the fault's own checks). The tests below then look closer at what the runs left behind."""

from __future__ import annotations

import hashlib
import json
import re

import pytest

from quad_bringup import faults
from quad_recording.bag_recover import recover

pytestmark = pytest.mark.graph

SUBSET = ("bad_messages", "rejected_command_stream", "foreign_wrench_flood", "kill_altitude_controller",
          "kill_plant", "kill_recorder_quiet", "disk_full", "stop_plant", "term_launcher",
          "kill_altitude_controller_realtime", "kill_inner_container")


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    runs = tmp_path_factory.mktemp("faults")
    earlier = runs / "earlier"  # a finished run beside them: no fault may touch it (the full disk above all)
    (earlier / "bag").mkdir(parents=True)
    (earlier / "metrics.json").write_text('{"exit_status": "completed"}\n')
    (earlier / "bag" / "bag.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(1000))
    before = _digest(earlier)
    results = faults.run_suite([faults.BY_NAME[n] for n in SUBSET], runs, jobs=2)
    return {r.fault.name: r for r in results}, runs, before


def _digest(path):
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(path.rglob("*")) if p.is_file()}


def metrics_of(suite, name):
    return json.loads((suite[1] / name / "metrics.json").read_text())


def test_every_fault_ends_as_expected(suite):
    results, runs, before = suite
    failed = {n: (r.status, r.detail, r.findings, r.problems, r.notes[-3:]) for n, r in results.items() if not r.ok}
    assert not failed, failed
    assert _digest(runs / "earlier") == before


def test_bad_messages_are_rejected_counted_reported_and_never_reach_an_output(suite):
    result, metrics = suite[0]["bad_messages"], metrics_of(suite, "bad_messages")
    assert result.rejected == faults.expected_rejections() == 25
    # Every subscriber of each corrupted topic rejected each injected message (2 odom, 1 odom_outer, 2
    # reference, 1 accel_z, 1 accel_xy, 1 estimate, 2 wrench messages, and a wrench whose bytes are cut short).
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
    # Reported on /diagnostics: the bag holds one rejected_input warning per rejection.
    from rosbags.highlevel import AnyReader

    warnings = []
    with AnyReader([suite[1] / "bad_messages" / "bag"]) as reader:
        for conn, _, raw in reader.messages(connections=[c for c in reader.connections if c.topic == "/diagnostics"]):
            for status in reader.deserialize(raw, conn.msgtype).status:
                if status.message == "rejected_input":
                    warnings.append({kv.key: kv.value for kv in status.values})
    assert len(warnings) == 25 and all(w["tick"].isdigit() for w in warnings)
    assert {w["field"] for w in warnings} >= {"pose.pose.position.x", "accel.linear.z", "wrench.force.z", "points",
                                              "(message)"}
    # The recorder kept the injected messages (the bag shows the bus), and the count check says so: 11 more
    # than the graph published, on the topics they went to; the metrics skipped them.
    assert metrics["messages_surplus"] == {"/quad/odom": 2, "/quad/odom_outer": 1, "/quad/reference": 2,
                                           "/quad/cmd/accel_z": 1, "/quad/cmd/accel_xy": 1,
                                           "/quad/disturbance_estimate": 1, "/quad/cmd/wrench": 3}
    assert metrics["undecodable_messages"] == {"/quad/cmd/wrench": 1}
    assert {w["node"] for w in metrics["foreign_publishers"]} == {"fault_injector"}
    assert result.non_finite_outputs == 0 and metrics["failsafe"] is None and "metrics_error" not in metrics
    assert metrics["verdict"]["exit_code"] == 3  # completed, yet not a clean run


def test_a_foreign_node_outside_the_partition_reaches_nothing_and_is_named(suite):
    metrics = metrics_of(suite, "foreign_wrench_flood")
    assert not metrics["rejected_inputs"] and "messages_surplus" not in metrics
    writers = {(w["topic"], w["node"]) for w in metrics["foreign_publishers"]}
    assert writers == {("/quad/cmd/wrench", "_NODE_NAME_UNKNOWN_")}
    assert metrics["tracking"]["x"]["max_abs"] < 0.2  # the 2 kHz roll torques never flew


def test_a_killed_controller_is_named_and_the_plant_runs_its_failsafe(suite):
    metrics = metrics_of(suite, "kill_altitude_controller")
    fs = metrics["failsafe"]
    assert fs["suspect"] == "altitude_controller"  # found through the attitude node's stall report
    [death] = metrics["deaths"]
    assert death["process"] == "altitude_controller" and death["returncode"] == -9
    assert death["sim_time_s"] == fs["time_s"] >= faults.BY_NAME["kill_altitude_controller"].at_s
    assert metrics["unaccounted_publishers"] == ["altitude_controller"] and metrics["messages_lost"] == 0
    assert all(code is not None for code in metrics["exit_codes"].values())


def test_a_dead_outer_loop_of_a_real_time_run_is_caught(suite):
    """Issue 15, item 1: the attitude node flew on the dead altitude node's last Vz until the run ended
    `completed` with z 18 m off; its stale input now starts the failsafe, naming the altitude node."""
    metrics = metrics_of(suite, "kill_altitude_controller_realtime")
    fs = metrics["failsafe"]
    assert fs["suspect"] == "altitude_controller" and "no new message" in fs["detail"]
    assert metrics["tracking"]["z"]["max_abs"] < 1.0


def test_a_killed_plant_ends_the_run_and_the_others_exit_cleanly(suite):
    metrics = metrics_of(suite, "kill_plant")
    others = {n: c for n, c in metrics["exit_codes"].items() if n != "plant"}
    assert others and all(code == 0 for code in others.values()), others
    nodes = {p.stem for p in (suite[1] / "kill_plant" / "nodes").glob("*.json")}
    assert nodes == {"reference", "altitude_controller", "position_controller", "disturbance_observer",
                     "attitude_controller", "scene"}


def test_a_recorder_killed_after_a_quiet_flush_period_loses_nothing_published_before(suite, tmp_path):
    """The time part of the recorder's loss bound (docs/faults.md): once the graph has been quiet for longer
    than flush_period_s, a SIGKILL loses no message the surviving nodes had published."""
    from quad_recording.bag import topic_counts

    run_dir = suite[1] / "kill_recorder_quiet"
    report = recover(run_dir / "bag", tmp_path / "again")
    assert not report["corrupt"] and report["lost_bytes"] == 0
    recovered = topic_counts(tmp_path / "again")
    summaries = {p.stem: json.loads(p.read_text()) for p in (run_dir / "nodes").glob("*.json")}
    # The plant was stopped to quiet the graph; quad run's stop resumes it (SIGCONT with SIGTERM) to shut down,
    # and it may first finish the tick the stop interrupted (measured: one IMU message), which no recorder took.
    # Or the stop's SIGKILL comes first (the plant resumed only with the SIGTERM, 2 s before it): no summary.
    plant = summaries.pop("plant", None)
    resumed_odom = 0
    if plant is not None:
        assert plant["status"] == "stopped"
        resumed_odom = plant["published"]["/quad/odom"] - recovered["/quad/odom"]
        assert 0 <= resumed_odom <= 1
    checked = 0
    for node, summary in summaries.items():
        for topic, count in summary["published"].items():
            if topic != "/diagnostics":  # stall reports come during the quiet period itself
                assert recovered.get(topic, 0) == count, (node, topic)
                checked += 1
    observed = summaries["disturbance_observer"]["received"]["/quad/odom"]
    assert recovered["/quad/odom"] <= observed <= recovered["/quad/odom"] + resumed_odom and observed > 50
    assert checked >= 5


def test_a_full_disk_ends_the_run_with_the_reason(suite):
    metrics = metrics_of(suite, "disk_full")
    assert "File too large" in metrics["detail"]
    recorder = json.loads((suite[1] / "disk_full" / "recorder.json").read_text())
    assert recorder["clean"] is False and "Errno 27" in recorder["error"] and recorder["bag"] == "bag"


def test_a_stopped_plant_is_its_own_stall_not_a_lost_node(suite):
    """Issue 15, item 2: SIGSTOP of the plant for 2.5 s once ended in node_lost naming the healthy attitude
    controller; the plant now discounts the time it did not run itself."""
    metrics = metrics_of(suite, "stop_plant")
    assert metrics["failsafe"] is None and metrics["stalls"]["plant"]["max_s"] >= 2.0


def test_sigterm_to_quad_run_still_writes_the_summary(suite):
    metrics = metrics_of(suite, "term_launcher")
    assert metrics["detail"] == "SIGTERM to quad run" and metrics["messages_lost"] == 0
    assert json.loads((suite[1] / "term_launcher" / "run.json").read_text())["finished"] is True


def test_tools_join_a_run_in_its_partition_over_udp_only(suite):
    """A tool (here the bad_messages injector) is an ordinary process and the graph may run at real-time
    priority: over shared memory the two would share the locks of each other's ports (docs/faults.md)."""
    run = suite[1] / "bad_messages"
    info = json.loads((run / "run.json").read_text())
    own, tool = (run / info["profile"]).read_text(), (run / info["tool_profile"]).read_text()

    def transports(text):
        return re.search(r"<userTransports>(.*?)</userTransports>", text, flags=re.S).group(1)

    assert info["partition"] in own and info["partition"] in tool
    assert "quad_shm" in transports(own) and "quad_shm" not in transports(tool)
    assert "quad_udp_loopback" in transports(tool)
