"""A new trajectory through the real graph over DDS, as a member of a scenario distribution: the lockstep
graph equals the oracle bit for bit on the minimum-snap waypoint tour (its spline is built by SciPy in
the reference node's process and in the oracle's alike) with a drawn mass, disturbance and offset."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quad_bringup.distribution import load_member_config
from quad_bringup.simulator import simulate
from quad_cli import cli
from quad_common.shared_params import timing_from_params
from quad_recording.bag_signals import signal_log

pytestmark = pytest.mark.graph
DURATION = 0.6
DIST = """\
distribution:
  scenario: tour
  seed: 7
  mass_scale: [0.8, 1.2]
  disturbance: {amplitude: [1.0, 3.0]}
  initial_offset: {position_m: [-0.05, 0.05]}
"""


def test_a_distribution_member_on_the_waypoint_tour_through_the_graph_reproduces_the_oracle(tmp_path):
    dist = tmp_path / "dist.yaml"
    dist.write_text(DIST)
    code = cli.main(["run", "--scenario", str(dist), "--member", "3", "--duration", str(DURATION),
                     "--runs-dir", str(tmp_path), "--run-id", "tour", "--quiet"])
    run_dir = tmp_path / "tour"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert code == 0 and metrics["exit_status"] == "completed" and metrics["messages_lost"] == 0, metrics
    config = load_member_config(str(dist), 3, [f"plant.duration_s={DURATION}"])
    assert config.node("reference")["trajectory.type"] == "waypoints"
    assert config.node("plant")["uncertainty.mass_scale"] != 1.0  # the member's own draw
    oracle = simulate(config).log
    ticks = round(DURATION * 500)
    recorded = signal_log(run_dir / "bag", timing_from_params(config.node("plant")), 0.25, ticks=ticks)
    assert recorded["t"].size == oracle["t"].size == ticks
    assert np.ptp(oracle["x_d"]) > 1e-3 and np.ptp(oracle["z_d"]) > 1e-3  # the tour has started moving
    for name, values in oracle.items():
        assert np.array_equal(recorded[name], values), (name, np.max(np.abs(recorded[name] - values)))
