"""``quad replay`` and ``quad replay --check`` over DDS, against one recorded graph run.

Every process (the replay, a subscriber standing in for the user's nodes, the checked node) runs in a
leased domain with the loopback profile, inside a ProcessGroup that stops it whatever happens.
"""

from __future__ import annotations

import hashlib
import json
import sys
import textwrap
import time
from pathlib import Path

import pytest

from quad_bringup.dds import allocate_domain_id, graph_environment
from quad_bringup.launcher import ProcessGroup
from quad_cli import cli
from quad_recording.replay import load_recording

pytestmark = pytest.mark.graph
DURATION = 1.0  # s of recorded flight: 501 ticks

# Stands in for the nodes a user replays into: raw, reliable keep-all subscriptions to the given topics;
# records (topic, receive time, stamp, digest of the bytes). Controlled through files in CTL: `resume`
# makes it call the player's ~/resume service once each of its subscriptions has matched the player's
# publisher (discovery is not symmetric: a writer can match a reader before the reader knows the writer,
# and what it sends meanwhile arrives only when resent, late), `stop` makes it take what DDS still holds
# and write OUT.
SUBSCRIBER = textwrap.dedent("""
    import hashlib, json, sys, time
    from pathlib import Path
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_srvs.srv import Trigger
    from quad_recording.bag import stamp_ns_from_cdr
    from quad_common.message_types import message_class

    topics, ctl, out = json.loads(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("replay_test_subscriber")
    got, calls = [], []
    qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL, depth=1)
    subs = [node.create_subscription(message_class(type_name), name, lambda d, _n=name, _t=type_name: got.append(
                (_n, time.monotonic(), stamp_ns_from_cdr(d, _t), hashlib.sha1(d).hexdigest())), qos, raw=True)
            for name, type_name in topics.items()]
    (ctl / "up").touch()
    while not (ctl / "stop").exists():
        rclpy.spin_once(node, timeout_sec=0.02)
        if (ctl / "resume").exists() and not calls and all(s.get_publisher_count() >= 1 for s in subs):
            client = node.create_client(Trigger, "/quad_replay/resume")
            client.wait_for_service(timeout_sec=30)
            calls.append(time.monotonic())
            future = client.call_async(Trigger.Request())
            rclpy.spin_until_future_complete(node, future, timeout_sec=30)
            calls.append(future.result().message)
    idle = 0
    while idle < 10:  # the player waited for our acknowledgements: all of it is here, take it
        n = len(got)
        rclpy.spin_once(node, timeout_sec=0.01)
        idle = idle + 1 if len(got) == n else 0
    out.write_text(json.dumps({"got": got, "calls": calls}))
""")


@pytest.fixture(scope="module")
def run_dir(record_graph_run) -> Path:
    return record_graph_run(DURATION)


@pytest.fixture(scope="module")
def recording(run_dir):
    return load_recording(run_dir)


def _wait_for(path: Path, group: ProcessGroup, name: str, text: str | None = None, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not (path.exists() and (text is None or text in path.read_text())):
        assert group.returncode(name) is None, group.tail(name)
        assert time.monotonic() < deadline, f"{path} never showed {text!r}: {group.tail(name)}"
        time.sleep(0.05)


def replay(tmp_path: Path, recording, run_dir: Path, args: list[str], subscribe: dict[str, str],
           resume: bool = False) -> tuple[int, str, dict]:
    """Run ``quad replay RUN ARGS`` into a subscriber of ``subscribe`` ({topic: type}); returns the replay's
    exit code and output, and what the subscriber received."""
    ctl = tmp_path / f"ctl-{time.monotonic_ns()}"
    ctl.mkdir()
    out = ctl / "received.json"
    with allocate_domain_id() as lease, ProcessGroup(ctl / "logs") as group:
        env = graph_environment(int(lease))
        group.start("subscriber", [sys.executable, "-c", SUBSCRIBER, json.dumps(subscribe), str(ctl), str(out)],
                    env=env)
        _wait_for(ctl / "up", group, "subscriber")
        group.start("replay", [sys.executable, "-m", "quad_cli.cli", "replay", str(run_dir), "--domain-id",
                               str(int(lease)), "--wait-for-subscribers", "1", *args], env=env)
        if resume:
            _wait_for(group.log_path("replay"), group, "replay", "paused")
            (ctl / "resume").touch()
        code = group.wait("replay", timeout=120)
        (ctl / "stop").touch()
        assert group.wait("subscriber", timeout=60) == 0, group.tail("subscriber")
        return code, group.log_path("replay").read_text(), json.loads(out.read_text())


def _types(recording, names) -> dict[str, str]:
    return {n: recording.topics[n].type_name for n in names}


def _recorded(recording, topic: str, start_ns: int = 0) -> list[tuple[int, str]]:
    return [(log, hashlib.sha1(data).hexdigest()) for t, log, data in recording.messages
            if t == topic and log >= start_ns]


def _received(result: dict, topic: str) -> list[tuple[int, str]]:
    return [(stamp, digest) for t, _, stamp, digest in result["got"] if t == topic]


def _span(result: dict) -> float:
    times = [t for _, t, _, _ in result["got"]]
    return max(times) - min(times)


def test_replay_delivers_every_message_of_every_topic_in_order(tmp_path, recording, run_dir):
    topics = list(recording.topics)
    code, log, result = replay(tmp_path, recording, run_dir, ["--rate", "2"], _types(recording, topics))
    assert code == 0, log
    for topic in topics:  # every message, byte for byte, in the recorded order
        assert _received(result, topic) == _recorded(recording, topic), topic


# The outer-rate topics (about 500 messages per recorded second): a Python subscriber keeps up with them
# at rate 2, so its receive times measure the player's pacing rather than its own backlog (with all
# 3500 messages per second it does not: measured 0.91 s at rate 2 against 1.06 s at rate 1).
OUTER_TOPICS = ["/clock", "/quad/odom_outer", "/quad/reference", "/quad/cmd/accel_z", "/quad/cmd/accel_xy"]


def test_replay_at_rate_2_takes_half_the_wall_time_of_rate_1(tmp_path, recording, run_dir):
    """Started paused and resumed by the subscriber once it knows every publisher: without that, one run in
    four measured 0.2 s at rate 2, the first messages arriving late in one burst (resent after discovery)."""
    spans = {}
    for rate in ("1", "2"):
        code, log, result = replay(tmp_path, recording, run_dir,
                                   ["--rate", rate, "--start-paused", "--topics", *OUTER_TOPICS],
                                   _types(recording, OUTER_TOPICS), resume=True)
        assert code == 0, log
        for topic in OUTER_TOPICS:
            assert _received(result, topic) == _recorded(recording, topic), (rate, topic)
        spans[rate] = _span(result)
    assert spans["1"] > 0.8 * DURATION, spans  # paced: the recorded second takes about a second
    assert 0.35 < spans["2"] / spans["1"] < 0.7, spans


def test_topics_remap_and_start_offset(tmp_path, recording, run_dir):
    code, log, result = replay(
        tmp_path, recording, run_dir,
        ["--topics", "/quad/odom_outer", "/quad/cmd/accel_z", "--remap", "/quad/cmd/accel_z:=/elsewhere/accel_z",
         "--start-offset", "0.5"],
        {**_types(recording, ["/quad/odom_outer", "/quad/cmd/accel_z", "/quad/odom"]),
         "/elsewhere/accel_z": recording.topics["/quad/cmd/accel_z"].type_name})
    assert code == 0, log
    assert _received(result, "/quad/odom_outer") == _recorded(recording, "/quad/odom_outer", 500_000_000)
    assert _received(result, "/elsewhere/accel_z") == _recorded(recording, "/quad/cmd/accel_z", 500_000_000)
    assert _received(result, "/quad/cmd/accel_z") == []  # remapped away
    assert _received(result, "/quad/odom") == []  # not selected


def test_exclude_topics_and_our_own_clock(tmp_path, recording, run_dir):
    code, log, result = replay(tmp_path, recording, run_dir,
                               ["--exclude-topics", "/quad/odom", "/quad/imu", "--clock", "50", "--rate", "4"],
                               _types(recording, recording.topics))  # --wait-for-subscribers: all
    assert code == 0, log
    assert _received(result, "/quad/odom") == []
    assert _received(result, "/quad/reference") == _recorded(recording, "/quad/reference")
    clock = [stamp for stamp, _ in _received(result, "/clock")]
    bag_clock = _recorded(recording, "/clock")
    # 0.25 s of wall time at 50 Hz: about a dozen of ours, none of the bag's 101 (every 10 ms of sim time).
    assert 2 <= len(clock) < len(bag_clock) // 2, clock
    # Not also "some stamp off the bag's 10 ms grid": the clock is never ahead of the next message, so a
    # replay that runs behind (a loaded machine) publishes the next messages' stamps, all on that grid
    # (failed so once in a full suite). The count above tells ours from the bag's.
    assert clock == sorted(clock) and clock[-1] == recording.messages[-1][1]


def test_start_paused_waits_for_the_resume_service(tmp_path, recording, run_dir):
    code, log, result = replay(tmp_path, recording, run_dir, ["--start-paused", "--topics", "/quad/odom_outer"],
                               _types(recording, ["/quad/odom_outer"]), resume=True)
    assert code == 0, log
    called_at, answer = result["calls"]
    assert answer == "resume"
    assert _received(result, "/quad/odom_outer") == _recorded(recording, "/quad/odom_outer")
    assert min(t for _, t, _, _ in result["got"]) > called_at  # nothing went out before we resumed


def check(run_dir: Path, *args: str) -> tuple[int, str]:
    with ProcessGroup(run_dir.parent / f"check-logs-{time.monotonic_ns()}") as group:
        group.start("check", [sys.executable, "-m", "quad_cli.cli", "replay", str(run_dir), *args])
        code = group.wait("check", timeout=180)
        return code, group.log_path("check").read_text()


@pytest.mark.parametrize("node", ["attitude", "observer", "altitude", "position", "reference"])
def test_check_passes_bit_identical_on_the_untouched_run(run_dir, node):
    code, out = check(run_dir, "--check", node)
    assert code == 0, out
    assert "MATCH" in out and "bit-identical: yes" in out
    ticks = 501 if node in ("attitude", "observer") else 101
    assert f"{ticks} ticks compared" in out


def test_check_fails_on_a_changed_gain_naming_the_field_and_first_tick(run_dir):
    code, out = check(run_dir, "--check", "altitude", "--set", "altitude_controller.adiftsmc.lambda_z=40")
    assert code == 1, out
    assert "MISMATCH" in out and "/quad/cmd/accel_z" in out and "accel.linear.z" in out
    assert "first divergence at tick 0" in out
    # A gain that changes half-way (a schedule): the divergence starts exactly there.
    code, out = check(run_dir, "--check", "attitude", "--set",
                      "attitude_controller.schedule=['0.5:nftsmc.rho=[1.0,1.0,1.0]']")
    assert code == 1, out
    assert "first divergence at tick 250 (t = 0.500 s)" in out and "wrench.torque" in out


def test_check_refuses_bad_input_before_starting_anything(run_dir, tmp_path, capsys):
    import shutil

    assert cli.main(["replay", str(run_dir), "--check", "plant"]) == 2
    assert "not a controller node" in capsys.readouterr().err
    assert cli.main(["replay", str(run_dir), "--check", "altitude", "--set", "altitude_controller.no_such=1"]) == 2
    assert "'no_such' is not a parameter of altitude_controller" in capsys.readouterr().err
    shutil.copytree(run_dir / "bag", tmp_path / "bare")
    assert cli.main(["replay", str(tmp_path / "bare"), "--check", "altitude"]) == 2
    assert "--check needs the run's parameters" in capsys.readouterr().err


def test_check_of_a_run_that_ended_at_a_limit_compares_what_the_bag_holds(record_graph_run):
    tilted = record_graph_run(DURATION, "plant.limits.max_tilt_rad=0.1", expect=3)
    metrics = json.loads((tilted / "metrics.json").read_text())
    assert metrics["exit_status"] == "tilt_limit", metrics
    code, out = check(tilted, "--check", "attitude")
    assert code == 0, out
    assert f"{metrics['ticks'] + 1} ticks compared (0..{metrics['ticks']})" in out and "bit-identical: yes" in out


def test_check_stops_at_a_runtime_switch_the_bag_cannot_replay(run_dir, tmp_path):
    """A `quad param set` during the run leaves a `switch` record without the new values: the check
    compares the ticks before it and says why it stopped there."""
    import shutil

    from rclpy.serialization import serialize_message

    from quad_common import messages
    from quad_recording.bag import BagWriter

    switched = tmp_path / "switched"
    switched.mkdir()
    shutil.copy(run_dir / "params.yaml", switched / "params.yaml")
    tick, ns = 100, 200_000_000
    record = serialize_message(messages.diagnostics_msg(ns, "attitude_controller", "ok", "switch", {
        "tick": tick, "from": "nftsmc", "to": "nftsmc", "changed": "['nftsmc.rho']"}))
    recording = load_recording(run_dir)
    with BagWriter(switched / "bag") as bag:
        for name in recording.topics:
            bag.add_topic(name)
        for topic, log, data in recording.messages:
            if record is not None and log > ns:
                bag.write_raw("/diagnostics", ns, record)
                record = None
            bag.write_raw(topic, log, data)
    # The checked node's own gain change comes later (tick 250): it is not reached.
    code, out = check(switched, "--check", "attitude", "--set",
                      "attitude_controller.schedule=['0.5:nftsmc.rho=[1.0,1.0,1.0]']")
    assert code == 0, out
    assert "100 ticks compared (0..99)" in out and "ticks from 100 on are not compared" in out
