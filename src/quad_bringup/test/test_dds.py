"""Domain leases are exclusive across processes; the default environment binds loopback only."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import quad_bringup
import quad_common
from quad_bringup.dds import (
    allocate_domain_id,
    clear_stale_shared_memory,
    domain_ports_busy,
    fastdds_profile_path,
    graph_environment,
    udp_sockets_of,
)


@pytest.fixture
def lock_dir(tmp_path, monkeypatch) -> Path:
    # Private locks for the lease logic itself; graph tests use the real, shared directory.
    monkeypatch.setenv("QUAD_DDS_LOCK_DIR", str(tmp_path / "locks"))
    return tmp_path / "locks"


def test_stale_shared_memory_ports_of_the_leased_domain_are_removed_and_live_ones_kept(tmp_path):
    """A port's lock left held by a killed process hangs the next participant that opens the port: the ports of
    the leased domain that no process maps go; a mapped one, and other domains' ports, stay."""
    import mmap

    shm = tmp_path / "shm"
    shm.mkdir()
    domain = 20  # ports 12400..12649
    stale = ["fastrtps_port12411", "sem.fastrtps_port12411_mutex", "fastrtps_port12415_el"]
    live = ["fastrtps_port12413", "sem.fastrtps_port12413_mutex"]
    others = ["fastrtps_port12661", "sem.fastrtps_port12661_mutex", "fastrtps_0a1b2c", "unrelated"]
    for name in stale + live + others:
        (shm / name).write_bytes(b"\0" * 4096)
    with open(shm / "fastrtps_port12413", "r+b") as f, mmap.mmap(f.fileno(), 4096):  # a live participant's
        removed = clear_stale_shared_memory(domain, str(shm))
    assert sorted(removed) == sorted(stale)
    assert sorted(p.name for p in shm.iterdir()) == sorted(live + others)
    assert sorted(clear_stale_shared_memory(domain, str(shm))) == sorted(live)  # unmapped now: stale in turn
    assert clear_stale_shared_memory(7, str(tmp_path / "absent")) == []


def test_leases_are_distinct_and_reusable(lock_dir):
    leases = [allocate_domain_id(1, 8, skip_busy_ports=False) for _ in range(8)]
    assert sorted(lease.domain_id for lease in leases) == list(range(1, 9))
    with pytest.raises(RuntimeError, match="no free ROS_DOMAIN_ID"):
        allocate_domain_id(1, 8, skip_busy_ports=False)
    leases[3].release()
    leases[3].release()  # idempotent
    again = allocate_domain_id(1, 8, skip_busy_ports=False)
    assert again.domain_id == leases[3].domain_id
    for lease in leases + [again]:
        lease.release()


def test_a_held_id_is_refused_to_another_process(lock_dir):
    probe = textwrap.dedent("""
        import sys
        from quad_bringup.dds import allocate_domain_id
        try:
            lease = allocate_domain_id(5, 5, skip_busy_ports=False)
        except RuntimeError:
            print("refused")
        else:
            print("got", lease.domain_id)
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(Path(quad_common.__file__).parents[1]), str(Path(quad_bringup.__file__).parents[1])]))
    run = lambda: subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,  # noqa: E731
                                 text=True, timeout=30).stdout.strip()
    with allocate_domain_id(5, 5, skip_busy_ports=False) as lease:
        assert lease.held
        assert run() == "refused"
    assert not lease.held
    assert run() == "got 5"  # the lock died with the descriptor, the file stays


def test_busy_ports_are_detected(lock_dir):
    # Occupy participant 1's unicast discovery port of domain 200 the way a foreign DDS tool would.
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("0.0.0.0", 7400 + 250 * 200 + 12))
    except OSError:
        pytest.skip("port taken already")
    try:
        assert domain_ports_busy(200)
        with pytest.raises(RuntimeError):
            allocate_domain_id(200, 200)
    finally:
        s.close()
    assert not domain_ports_busy(200)


def test_graph_environment():
    env = graph_environment(42)
    assert env["ROS_DOMAIN_ID"] == "42"
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"  # see the dds module docstring
    assert Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]) == fastdds_profile_path()
    assert env["ROS_LOCALHOST_ONLY"] == "" and env["ROS_STATIC_PEERS"] == ""
    net = graph_environment(42, network=True)
    assert net["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and net["FASTRTPS_DEFAULT_PROFILES_FILE"] == ""
    with pytest.raises(ValueError):
        graph_environment(233)


NODE = textwrap.dedent("""
    import time
    import rclpy
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node("socket_probe")
    node.create_publisher(String, "/probe", 10)
    node.create_subscription(String, "/probe", lambda m: None, 10)
    print("up", flush=True)
    time.sleep(30)
""")


@pytest.mark.graph
def test_a_node_binds_loopback_only():
    with allocate_domain_id() as lease:
        env = dict(os.environ, **graph_environment(lease.domain_id))
        proc = subprocess.Popen([sys.executable, "-c", NODE], env=env, stdout=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == "up"
            time.sleep(0.5)  # let discovery open whatever it opens
            sockets = udp_sockets_of(proc.pid)
        finally:
            proc.kill()
            proc.wait()
            proc.stdout.close()
    assert sockets, "no UDP socket at all: is the probe measuring the right process?"
    assert {addr for addr, _ in sockets} == {"127.0.0.1"}, sockets
    base = 7400 + 250 * lease.domain_id
    assert base not in {port for _, port in sockets}  # no multicast discovery socket


POLICIES = textwrap.dedent("""
    import os, time
    import rclpy
    from quad_bringup.scheduling import thread_stat
    rclpy.init()
    node = rclpy.create_node("policy_probe")
    time.sleep(0.3)
    for tid in os.listdir(f"/proc/{os.getpid()}/task"):
        comm, fields = thread_stat(os.getpid(), tid)
        print(comm, fields[41 - 3])  # field 41 of proc(5): the scheduling policy
""")


@pytest.mark.graph
@pytest.mark.parametrize("network", [False, True])
def test_the_asynchronous_sender_thread_never_runs_at_real_time_priority(tmp_path, network):
    """Under quad run --priority every thread inherits SCHED_FIFO; the profile puts Fast DDS's asynchronous
    sender (dds.asyn.*, which once spun at 100 % and starved the machine) back at SCHED_OTHER, the loopback
    profile and the --network one alike."""
    from quad_bringup.dds import run_profile_xml

    if subprocess.run(["chrt", "-f", "10", "true"], capture_output=True).returncode != 0:
        pytest.skip("chrt -f is not allowed here (it needs root or CAP_SYS_NICE)")
    profile = tmp_path / "fastdds.xml"
    profile.write_text(run_profile_xml(network, "quad-test-partition"))
    with allocate_domain_id() as lease:
        env = dict(os.environ, **graph_environment(lease.domain_id, network=network, profile=profile))
        out = subprocess.run(["chrt", "-f", "10", sys.executable, "-c", POLICIES], env=env, capture_output=True,
                             text=True, timeout=60)
    policies = dict(line.rsplit(" ", 1) for line in out.stdout.splitlines())
    assert policies.get("dds.asyn.0.0") == "0", (policies, out.stderr[-500:])  # SCHED_OTHER
    assert policies.get("python") == "1" and policies.get("dds.ev.0") == "1", policies  # the rest: SCHED_FIFO
