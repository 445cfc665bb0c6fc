"""``quad run --compose``: every node in one process (quad_bringup.container), still over DDS, gives
the in-process oracle's signal log bit for bit, with nothing lost."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quad_bringup.bag_signals import signal_log
from quad_bringup.cli import main
from quad_bringup.container import COMPONENTS
from quad_bringup.graph_config import load_run_config
from quad_bringup.simulator import simulate
from quad_common.shared_params import model_from_params, timing_from_params

DURATION = 0.4


@pytest.mark.graph
def test_composed_run_matches_the_oracle_exactly(tmp_path):
    code = main(["run", "--compose", "--duration", str(DURATION), "--runs-dir", str(tmp_path), "--quiet",
                 "--run-id", "c"])
    run_dir = tmp_path / "c"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["exit_status"] == "completed", metrics.get("detail")
    assert metrics["messages_lost"] == 0, metrics["messages"]
    assert metrics["composed"] is True
    assert metrics["exit_codes"] == {"container": 0}
    assert code == 0
    assert metrics["recorder"]["clean"]

    config = load_run_config("paper", [f"plant.duration_s={DURATION}"])
    oracle = simulate(config)
    plant = json.loads((run_dir / "nodes" / "plant.json").read_text())
    assert plant["status"] == "completed"
    assert plant["ticks"] == oracle.ticks == round(DURATION * timing_from_params(config.node("plant")).inner_rate_hz)
    # Every node wrote its exit summary; the recorder closed its bag.
    assert {p.stem for p in (run_dir / "nodes").glob("*.json")} == set(COMPONENTS) == {
        "plant", "reference", "altitude_controller", "position_controller", "disturbance_observer",
        "attitude_controller", "scene"}

    log = signal_log(run_dir / "bag", timing_from_params(config.node("plant")),
                     model_from_params(config.node("plant")).arm_length, ticks=plant["ticks"])
    assert log.keys() == oracle.log.keys()
    for name, expected in oracle.log.items():
        assert log[name].shape == expected.shape, name
        assert np.array_equal(log[name], expected, equal_nan=True), (
            f"{name}: first difference at tick {int(np.argmax(log[name] != expected))}")
