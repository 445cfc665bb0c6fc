"""The recorder node in a real (small) graph: nothing lost, in order, log time = stamp, domains isolated."""

from __future__ import annotations

import os
import signal
import sys
import textwrap
import time
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

import quad_bringup
import quad_common
import quad_recording
from quad_bringup.dds import allocate_domain_id, graph_environment
from quad_bringup.launcher import ProcessGroup
from quad_common.topics import ALL_TOPICS
from quad_recording.bag import read_messages
from quad_recording.recorder_node import read_summary, wait_until_ready

pytestmark = pytest.mark.graph

# A stand-in for the plant: /clock and /quad/odom with the table's QoS, stamped k ms. It waits until
# the recorder is matched (as the plant must before tick 0), and publishes in batches acknowledged
# by every reader, the way lockstep paces the plant, so its keep-last history never overflows.
PUBLISHER = textwrap.dedent("""
    import sys, time
    import rclpy
    from rclpy.duration import Duration
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from quad_common.topics import CLOCK, ODOM, to_rclpy_qos

    n, frame = int(sys.argv[1]), sys.argv[2]
    rclpy.init()
    node = rclpy.create_node("test_publisher")
    pubs = [node.create_publisher(Clock, CLOCK.name, to_rclpy_qos(CLOCK.qos)),
            node.create_publisher(Odometry, ODOM.name, to_rclpy_qos(ODOM.qos))]
    deadline = time.monotonic() + 10
    while any(p.get_subscription_count() < 1 for p in pubs):
        if time.monotonic() > deadline:
            sys.exit("recorder never matched")
        time.sleep(0.01)
    clock, odom = Clock(), Odometry()
    odom.header.frame_id = frame
    for k in range(n):
        sec, nsec = divmod(k * 1_000_000, 1_000_000_000)
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nsec
        odom.pose.pose.position.x = float(k)
        pubs[0].publish(clock)
        pubs[1].publish(odom)
        if k % 50 == 49 or k == n - 1:
            for p in pubs:
                if not p.wait_for_all_acked(Duration(seconds=10)):
                    sys.exit("not acknowledged")
    print("subscriptions", [p.get_subscription_count() for p in pubs], flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")


def _child_env(domain_id: int) -> dict[str, str]:
    env = graph_environment(domain_id)
    # The children import the packages from the same source tree as this test.
    paths = [str(Path(quad_common.__file__).parents[1]), str(Path(quad_bringup.__file__).parents[1]),
             str(Path(quad_recording.__file__).parents[1])]
    env["PYTHONPATH"] = os.pathsep.join(paths + [p for p in [os.environ.get("PYTHONPATH")] if p])
    return env


def _start_recorder(group: ProcessGroup, name: str, bag: Path, env: dict, *extra: str) -> None:
    group.start(name, [sys.executable, "-m", "quad_recording.recorder_node", "--ros-args",
                       "-p", f"output_dir:={bag}", *extra], env=env)


def _check_bag(bag: Path, n: int, frame: str) -> None:
    clock, odom = [], []
    for topic, log_time, msg in read_messages(bag):
        if topic == "/clock":
            assert log_time == msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
            clock.append(log_time)
        else:
            assert topic == "/quad/odom"
            assert log_time == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert msg.header.frame_id == frame
            odom.append(int(msg.pose.pose.position.x))
    assert clock == [k * 1_000_000 for k in range(n)]
    assert odom == list(range(n))


def _summary_ok(summary: dict, n: int) -> None:
    assert summary["clean"], summary["error"]
    assert summary["counts"]["/clock"] == n
    assert summary["counts"]["/quad/odom"] == n
    assert summary["total"] == 2 * n
    assert summary["rejected"] == {} and summary["out_of_order"] == {}


def test_records_every_message_in_order(tmp_path):
    n = 400
    with allocate_domain_id() as lease, ProcessGroup(tmp_path / "logs") as group:
        env = _child_env(lease.domain_id)
        bag = tmp_path / "run" / "bag"
        _start_recorder(group, "recorder", bag, env)
        ready = wait_until_ready(bag, timeout=15, alive=lambda: group.returncode("recorder") is None)
        assert ready["pid"] == group.pid("recorder")
        assert ready["topics"] == [t.name for t in ALL_TOPICS]  # all of quad_common.topics by default

        group.start("publisher", [sys.executable, "-c", PUBLISHER, str(n), "world"], env=env)
        assert group.wait("publisher", timeout=20) == 0, group.tail("publisher")
        assert group.tail("publisher") == "subscriptions [1, 1]"
        codes = group.stop(grace_s=10, names=["recorder"])
        assert codes["recorder"] == 0, group.tail("recorder")

    summary = read_summary(bag)
    _summary_ok(summary, n)
    assert set(summary["counts"]) == {t for t in ready["topics"]}
    assert not (tmp_path / "run" / "recorder.ready").exists()
    _check_bag(bag, n, "world")


def test_two_domains_do_not_cross_talk(tmp_path):
    runs = {"a": 150, "b": 230}
    leases = [allocate_domain_id(), allocate_domain_id()]
    try:
        assert leases[0].domain_id != leases[1].domain_id
        with ProcessGroup(tmp_path / "logs") as group:
            for name, lease in zip(runs, leases):
                env = _child_env(lease.domain_id)
                _start_recorder(group, f"recorder_{name}", tmp_path / name / "bag", env,
                                "-p", "topics:=[/clock, /quad/odom]")
            for (name, n), lease in zip(runs.items(), leases):
                recorder = f"recorder_{name}"
                wait_until_ready(tmp_path / name / "bag", timeout=15,
                                 alive=lambda r=recorder: group.returncode(r) is None)
                group.start(f"publisher_{name}", [sys.executable, "-c", PUBLISHER, str(n), name],
                            env=_child_env(lease.domain_id))
            for name in runs:
                assert group.wait(f"publisher_{name}", timeout=20) == 0, group.tail(f"publisher_{name}")
                # One subscriber per topic: its own recorder, not the other domain's. (The last line:
                # Fast DDS may log to the same stream first, e.g. a shared-memory port lock it could not
                # take while other graphs ran on the machine, which it then works around.)
                assert group.tail(f"publisher_{name}").splitlines()[-1] == "subscriptions [1, 1]"
            codes = group.stop(grace_s=10)
            assert codes["recorder_a"] == 0 and codes["recorder_b"] == 0
    finally:
        for lease in leases:
            lease.release()
    for name, n in runs.items():
        summary = read_summary(tmp_path / name / "bag")
        _summary_ok(summary, n)
        assert set(summary["counts"]) == {"/clock", "/quad/odom"}
        _check_bag(tmp_path / name / "bag", n, name)


def test_refuses_an_existing_output_dir(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    with allocate_domain_id() as lease, ProcessGroup(tmp_path / "logs") as group:
        _start_recorder(group, "recorder", bag, _child_env(lease.domain_id))
        assert group.wait("recorder", timeout=15) == 2
        assert "exists already" in group.tail("recorder")
    assert list(bag.iterdir()) == []
    assert not (tmp_path / "recorder.json").exists()


def test_sigkilled_recorder_leaves_its_flushed_chunks(tmp_path):
    n = 200
    with allocate_domain_id() as lease, ProcessGroup(tmp_path / "logs") as group:
        env = _child_env(lease.domain_id)
        bag = tmp_path / "run" / "bag"
        _start_recorder(group, "recorder", bag, env, "-p", "topics:=[/clock, /quad/odom]",
                        "-p", "flush_period_s:=0.2")
        wait_until_ready(bag, timeout=15, alive=lambda: group.returncode("recorder") is None)
        group.start("publisher", [sys.executable, "-c", PUBLISHER, str(n), "world"], env=env)
        assert group.wait("publisher", timeout=20) == 0, group.tail("publisher")
        time.sleep(1.0)  # several flush periods: everything received is in completed chunks now
        os.killpg(group.pid("recorder"), signal.SIGKILL)
        assert group.wait("recorder", timeout=5) == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()  # no clean close: only what the flushes wrote
    assert not (tmp_path / "run" / "recorder.json").exists()
    log_times = {"/clock": [], "/quad/odom": []}
    channels = {}
    with open(bag / "bag.mcap", "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    log_times[channels[record.channel_id]].append(record.log_time)
        except EndOfFile:
            pass
    expected = [k * 1_000_000 for k in range(n)]
    assert log_times == {"/clock": expected, "/quad/odom": expected}
