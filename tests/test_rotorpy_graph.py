"""The real graph over DDS with RotorPy's Multirotor as the plant (plant.dynamics: rotorpy), its 5 ms motor
lag, the observer on the rotor telemetry, the allocation and sensor noise on: it completes, records every
message (the ground truth and RotorPy's rotor speeds too), and its signal log equals the in-process
oracle's on the same model bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from quad_bringup.graph_config import load_run_config
from quad_bringup.simulator import simulate
from quad_cli import cli
from quad_common.shared_params import timing_from_params
from quad_recording.bag_signals import signal_log

pytestmark = pytest.mark.graph
DURATION = 0.4  # s: 200 ticks; the shipped rotorpy scenario (the paper's, flown by RotorPy)
NOISE = ["plant.noise.seed=5", "plant.noise.odometry.position_std_m=[0.001, 0.001, 0.001]",
         "plant.noise.odometry.rate_std_rad_s=[0.002, 0.002, 0.002]",
         "plant.noise.imu.linear_acceleration_std_m_s2=[0.05, 0.05, 0.05]"]


def test_rotorpy_graph_run_equals_the_oracle_bit_for_bit(tmp_path):
    code = cli.main(["run", "--scenario", "rotorpy", "--duration", str(DURATION), "--runs-dir", str(tmp_path),
                     "--run-id", "r", "--quiet", *(a for o in NOISE for a in ("--set", o))])
    run_dir = tmp_path / "r"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert code == 0 and metrics["exit_status"] == "completed", metrics.get("detail")
    assert metrics["messages_lost"] == 0, metrics["messages"]
    for topic, n in metrics["messages"].items():
        assert n["published"] == n["recorded"] > 0, topic
    params = yaml.safe_load((run_dir / "params.yaml").read_text())["plant"]["ros__parameters"]
    assert params["dynamics"] == "rotorpy" and params["rotor"]["time_constant_s"] == 0.005
    assert metrics["messages"]["/quad/ground_truth"]["recorded"] == metrics["messages"]["/quad/rotor_speeds"][
        "recorded"] == round(DURATION * 500) + 1

    config = load_run_config("rotorpy", [f"plant.duration_s={DURATION}", *NOISE])
    oracle = simulate(config)
    assert oracle.status == "completed"
    ticks = round(DURATION * 500)
    recorded = signal_log(run_dir / "bag", timing_from_params(config.node("plant")), 0.25, ticks=ticks)
    assert recorded["t"].size == oracle.log["t"].size == ticks
    for name, values in oracle.log.items():
        assert np.array_equal(recorded[name], values), (name, np.max(np.abs(recorded[name] - values)))
    # The two models part within the run: the recording is RotorPy's, not the paper model's.
    paper = simulate(load_run_config("paper", [f"plant.duration_s={DURATION}", *NOISE])).log
    assert not np.array_equal(paper["psi_dot"], recorded["psi_dot"])
    assert not np.array_equal(paper["w1"], recorded["w1"])
