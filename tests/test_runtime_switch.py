"""Runtime changes over the standard parameter services: quad param against a running graph."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from quad_recording.bag import read_messages

pytestmark = pytest.mark.graph


def quad(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "quad_cli.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


@dataclass
class LiveRun:
    """A graph still flying: its run directory, and a way to stop it (Ctrl-C)."""

    path: Path
    proc: subprocess.Popen

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.communicate(timeout=60)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()


@pytest.fixture(scope="module")
def running_graph(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    proc = subprocess.Popen([sys.executable, "-m", "quad_cli.cli", "run", "--duration", "120", "--runs-dir",
                             str(runs), "--run-id", "live", "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    run = LiveRun(runs / "live", proc)
    try:
        plant_log = run.path / "logs" / "plant.log"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (plant_log.exists() and "progress" in plant_log.read_text()):
            time.sleep(0.2)
        yield run
    finally:
        run.stop()


def param(run, *args):
    return quad("param", "--run", str(run.path), *args)


def test_get_reads_the_running_value(running_graph):
    out = param(running_graph, "get", "altitude_controller", "adiftsmc.lambda_z", "controller")
    assert out.returncode == 0, out.stderr
    assert "adiftsmc.lambda_z: 50.0" in out.stdout and "controller: adiftsmc" in out.stdout


def test_unknown_names_and_empty_lists_are_answered(running_graph):
    """Issue 15, item 11: `get NODE unknown` and `get` of an empty list printed nothing and exited 0; `set`
    of the empty list said the node had no such parameter; options after the action were refused."""
    out = param(running_graph, "get", "altitude_controller", "nope", "controller")
    assert out.returncode == 1 and out.stderr.strip() == (
        "quad param: node 'altitude_controller' has no parameter 'nope' (quad param list altitude_controller shows "
        "them all)")
    out = quad("param", "get", "altitude_controller", "schedule", "--run", str(running_graph.path))
    assert out.returncode == 0 and out.stdout.strip() == "schedule: []", out.stderr
    out = param(running_graph, "set", "altitude_controller", "schedule", "['1.0:controller=pid']")
    assert out.returncode == 1 and "read-only parameter: schedule" in out.stderr  # not "no such parameter"


@pytest.mark.parametrize("node,name,value,reason", [
    ("attitude_controller", "controller", "bogus", "must be one of"),
    ("attitude_controller", "nftsmc.exponent_q", "1.5", "q > r"),
    ("altitude_controller", "adiftsmc.lambda_z", "fast", "type"),
    ("plant", "duration_s", "3.0", "read-only"),
    ("attitude_controller", "mapping.max_tilt", "0.3", "read-only"),
])
def test_bad_changes_are_refused_with_the_node_reason(running_graph, node, name, value, reason):
    out = param(running_graph, "set", node, name, value)
    assert out.returncode != 0
    assert reason in (out.stderr + out.stdout)


def test_accepted_changes_switch_at_a_tick_boundary_and_are_recorded(running_graph):
    for args in (("altitude_controller", "adiftsmc.lambda_z", "40"),
                 ("attitude_controller", "use_observer", "false"),
                 ("attitude_controller", "controller", "bsmc")):
        out = param(running_graph, "set", *args)
        assert out.returncode == 0, out.stderr
    assert "controller: bsmc" in param(running_graph, "get", "attitude_controller", "controller").stdout
    time.sleep(1.0)
    running_graph.stop()  # Ctrl-C, then read the switch records from the run's bag
    switches = [(s.name, {kv.key: kv.value for kv in s.values})
                for _, _, msg in read_messages(running_graph.path / "bag", ["/diagnostics"])
                for s in msg.status if s.message == "switch"]
    assert ("altitude_controller", "['adiftsmc.lambda_z']") in [(n, v["changed"]) for n, v in switches]
    attitude = [v for n, v in switches if n == "attitude_controller"]
    assert any(v["to"] == "bsmc" and v["from"] == "nftsmc" for v in attitude)
    # Every accepted change is in a record, those merged between two ticks too.
    requested = " ".join(v["requests"] for v in attitude)
    assert "'use_observer': False" in requested and "'controller': 'bsmc'" in requested
    metrics = json.loads((running_graph.path / "metrics.json").read_text())
    assert metrics["messages_lost"] == 0 and metrics["exit_status"] == "interrupted"
