"""A run split over two hosts: the plant and the recorder in one Linux network namespace, the controllers in
another, joined by a veth pair (quad_bringup.hosts). DDS discovers the peers by unicast to their named
addresses (no multicast, no shared memory); the run equals the oracle bit for bit and loses nothing. And a
host that does not answer, and a namespace that does not exist, are named. Needs root and ``ip``
(iproute2); the namespaces are deleted even when a test fails."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from quad_bringup.graph_config import load_run_config
from quad_bringup.hosts import hosts_layout_yaml, veth_namespaces
from quad_bringup.simulator import simulate
from quad_cli.cli import main
from quad_common.shared_params import timing_from_params
from quad_recording.bag_signals import signal_log

pytestmark = pytest.mark.graph
DURATION = 0.4


CONTROL = ["reference", "altitude_controller", "position_controller", "disturbance_observer", "attitude_controller",
           "scene"]


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=10)


@pytest.fixture(scope="module")
def two_hosts():
    """Two namespaces (vehicle, companion) joined by a veth pair (quad_bringup.hosts.veth_namespaces)."""
    if shutil.which("ip") is None:
        pytest.skip("needs 'ip' (iproute2) to create network namespaces")
    if os.geteuid() != 0:
        pytest.skip("needs root to create network namespaces (ip netns add)")
    # Root in a container without CAP_SYS_ADMIN cannot create one either: probe, and say what ip said.
    probe = f"quadprobe{os.getpid() % 100000}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True, timeout=10)
    if made.returncode != 0:
        pytest.skip(f"this machine cannot create network namespaces: ip netns add: {made.stderr.strip()}")
    subprocess.run(["ip", "netns", "del", probe], capture_output=True, timeout=10)
    with veth_namespaces(str(os.getpid() % 100000), subnet=16 + os.getpid() % 200) as hosts:
        yield hosts


def _layout_file(path, hosts, companion_netns=None):
    if companion_netns:
        hosts = {**hosts, "companion": {**hosts["companion"], "netns": companion_netns}}
    path.write_text(hosts_layout_yaml(hosts, {"io": ["plant", "recorder"], "control": CONTROL},
                                      {"vehicle": ["io"], "companion": ["control"]}))
    return path


def test_a_run_over_two_hosts_matches_the_oracle_and_loses_nothing(tmp_path, two_hosts):
    layout = _layout_file(tmp_path / "hosts.yaml", two_hosts)
    code = main(["run", "--layout", str(layout), "--duration", str(DURATION), "--runs-dir", str(tmp_path / "runs"),
                 "--quiet", "--run-id", "h"])
    run_dir = tmp_path / "runs" / "h"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert code == 0 and metrics["exit_status"] == "completed", metrics.get("detail")
    assert metrics["messages_lost"] == 0, metrics["messages"]
    assert set(metrics["layout"]["hosts"]) == {"vehicle", "companion"}
    # Each host's profile: UDP bound to its address, its peers named, no shared memory.
    profile = (run_dir / "fastdds-companion.xml").read_text()
    assert f"<address>{two_hosts['companion']['address']}</address>" in profile
    assert f"<address>{two_hosts['vehicle']['address']}</address>" in profile and "127.0.0.1" not in profile
    assert profile.count("<transport_id>quad_shm</transport_id>") == 1  # declared, not among the userTransports

    config = load_run_config("paper", [f"plant.duration_s={DURATION}"])
    oracle = simulate(config).log
    log = signal_log(run_dir / "bag", timing_from_params(config.node("plant")), 0.25, ticks=round(DURATION * 500))
    for name, expected in oracle.items():
        assert np.array_equal(log[name], expected), name


def test_a_host_that_does_not_answer_is_named_with_its_nodes(tmp_path, two_hosts):
    """The companion's link is down: nothing of it connects, and the start-up deadline names the host."""
    layout = _layout_file(tmp_path / "hosts.yaml", two_hosts)
    netns, veth = two_hosts["companion"]["netns"], two_hosts["companion"]["veth"]
    _ip("-n", netns, "link", "set", veth, "down")
    try:
        code = main(["run", "--layout", str(layout), "--duration", "0.2", "--runs-dir", str(tmp_path / "runs"),
                     "--quiet", "--run-id", "down", "--set", "/**.graph.startup_timeout_s=4"])
    finally:
        _ip("-n", netns, "link", "set", veth, "up")
    metrics = json.loads((tmp_path / "runs" / "down" / "metrics.json").read_text())
    assert code == 3 and metrics["exit_status"] == "startup_timeout"
    assert "host companion" in metrics["detail"] and "attitude_controller" in metrics["detail"], metrics["detail"]
    assert "within 4 s" in metrics["detail"]


def test_a_missing_namespace_is_refused_before_anything_starts(tmp_path, two_hosts, capsys):
    layout = _layout_file(tmp_path / "hosts.yaml", two_hosts, companion_netns="quad_no_such_netns")
    code = main(["run", "--layout", str(layout), "--duration", "0.2", "--runs-dir", str(tmp_path / "runs"),
                 "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "host companion" in err and "quad_no_such_netns" in err and "does not exist" in err
    assert not (tmp_path / "runs").exists() or list((tmp_path / "runs").iterdir()) == []
