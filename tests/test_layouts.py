"""Process layouts over DDS (quad_bringup.layouts): whatever shares a process, a lockstep run gives the
in-process oracle's signal log bit for bit, with nothing lost and every node's summary written. Short runs:
the per-node layout is tests/test_graph.py's."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quad_bringup.container import COMPONENTS
from quad_bringup.graph_config import load_run_config
from quad_bringup.layouts import PRESETS
from quad_bringup.simulator import simulate
from quad_cli.cli import main
from quad_common.shared_params import model_from_params, timing_from_params
from quad_recording.bag_signals import signal_log

pytestmark = pytest.mark.graph
DURATION = 0.4
#: Any grouping is allowed: the plant with the attitude node, the recorder with the reference.
ODD_LAYOUT = """groups:
  fast: [plant, attitude_controller]
  slow: [recorder, reference]
  rest: [altitude_controller, position_controller, disturbance_observer, scene]
"""


@pytest.fixture(scope="module")
def oracle():
    return simulate(load_run_config("paper", [f"plant.duration_s={DURATION}"]))


@pytest.mark.parametrize("layout", ["composed", "loops", "vehicle", "file"])
def test_every_layout_matches_the_oracle_exactly(tmp_path, oracle, layout):
    if layout == "file":
        (tmp_path / "odd.yaml").write_text(ODD_LAYOUT)
        layout = str(tmp_path / "odd.yaml")
    args = ["--compose"] if layout == "composed" else ["--layout", layout]  # --compose: the old spelling
    code = main(["run", *args, "--duration", str(DURATION), "--runs-dir", str(tmp_path / "runs"), "--quiet",
                 "--run-id", "c"])
    run_dir = tmp_path / "runs" / "c"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["exit_status"] == "completed", metrics.get("detail")
    assert metrics["messages_lost"] == 0, metrics["messages"]
    assert code == 0
    assert metrics["recorder"]["clean"]
    processes = metrics["layout"]["processes"]
    assert metrics["exit_codes"] == dict.fromkeys(processes, 0)  # one process per group, each ended normally
    if layout in PRESETS:
        assert processes == {g: list(nodes) for g, nodes in PRESETS[layout].items()}
    assert metrics["composed"] is (layout == "composed")

    config = load_run_config("paper", [f"plant.duration_s={DURATION}"])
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
