"""The whole proposed scheme in-process on the paper's scenario, and how a run fails."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_bringup.graph_config import load_run_config
from quad_bringup.simulator import COMPLETED, simulate
from quad_cli import cli
from quad_common.metrics import compute_metrics
from quad_common.params import ParameterError


@pytest.fixture(scope="module")
def paper_run():
    result = simulate(load_run_config("paper"))
    return result, compute_metrics(result.log)


def test_paper_scenario_completes_with_bounded_states(paper_run):
    result, _ = paper_run
    log = result.log
    assert result.status == COMPLETED and math.isclose(result.end_time, 15.0)
    for name in ("x", "y", "z"):
        assert np.all(np.isfinite(log[name])) and np.max(np.abs(log[name])) < 1.5
    tilt = np.arccos(np.cos(log["phi"]) * np.cos(log["theta"]))
    assert np.max(tilt) < 0.65  # the mapping's 0.6 rad limit, plus the filter's small overshoot
    assert np.max(np.abs(log["u1"])) < 20.0


# Bounds set from measurement (docs/results.md): RMSE after the 2 s settling window of the paper run was
# x 0.0118 m, y 0.0118 m, z 0.0298 m, phi 3.6e-4, theta 3.5e-4, psi 3.2e-5 rad (allocation prioritized,
# tilt against g; before both: x 0.0113 m, y 0.0112 m, z 0.0294 m, phi 4.2e-4, theta 4.8e-4, psi 3.2e-5 rad).
BOUNDS = {"x": 0.02, "y": 0.02, "z": 0.04, "phi": 2e-3, "theta": 2e-3, "psi": 2e-4}


def test_tracking_errors_after_the_settling_window_are_within_measured_bounds(paper_run):
    _, metrics = paper_run
    for axis, bound in BOUNDS.items():
        assert metrics["tracking"][axis]["rmse"] < bound, axis
        assert metrics["tracking"][axis]["max_abs"] < 3 * bound, axis


@pytest.mark.parametrize("tilt_reference,tracked", [("gravity", True), ("vertical", False)])
def test_a_vehicle_30_percent_lighter_tracks_with_the_tilt_against_g_and_not_with_the_printed_tilt(
        tilt_reference, tracked):
    """docs/paper-notes.md T15: the printed tilt makes the horizontal gain m / m_true (1.43); measured over
    15 s: x RMSE 0.0118 m against 0.227 m and tracking_lost (theta at 2.23 s). 4 s show the difference."""
    config = load_run_config("paper", ["plant.duration_s=4.0", "plant.uncertainty.mass_scale=0.7",
                                       f"attitude_controller.mapping.tilt_reference={tilt_reference}"])
    metrics = compute_metrics(simulate(config).log)
    worst = max(metrics["tracking"][a]["max_abs"] for a in ("x", "y"))
    assert (worst < 0.05) == tracked, worst  # max |e| over 2-4 s: measured 0.025 m and 0.23 m


def test_observer_estimates_the_attitude_disturbance(paper_run):
    _, metrics = paper_run
    for axis in ("phi", "theta", "psi"):
        assert metrics["observer"][axis]["rmse"] < 0.02  # of a 2 rad/s^2 disturbance


def test_attitude_tracking_is_far_better_with_the_observer_than_without(paper_run):
    _, with_observer = paper_run
    without = compute_metrics(simulate(load_run_config(
        "paper", ["attitude_controller.use_observer=false"])).log)
    for axis in ("phi", "theta", "psi"):
        assert without["tracking"][axis]["rmse"] > 10 * with_observer["tracking"][axis]["rmse"], axis


def test_a_diverging_run_stops_with_a_named_status_and_finite_log():
    result = simulate(load_run_config("paper", ["plant.disturbance.amplitude=[2, 2, 2, 400, 400, 400]"]))
    assert result.status in ("tilt_limit", "rate_limit", "non_finite_state")
    assert result.end_time < 15.0
    assert all(np.all(np.isfinite(v)) for v in result.log.values())


@pytest.mark.parametrize("scenario,overrides,match", [
    ("nonexistent", [], "unknown scenario 'nonexistent'"),
    ("missing.yaml", [], "does not exist"),
    ("paper", ["nobody.gain=1"], "unknown node 'nobody'"),
    ("paper", ["plant.no_such_param=1"], "is not a parameter"),
    ("paper", ["/**.timing.outer_rate_hz=300"], "must divide 'timing.inner_rate_hz'"),
    ("paper", ["altitude_controller.adiftsmc.exponent_q=7"], "0 < q < r"),
    ("paper", ["altitude_controller.adiftsmc.hover_thrust_time_constant=-1"], "hover_thrust_time_constant"),
    ("paper", ["altitude_controller.adiftsmc.hover_thrust_range=[1.2, 2]"], "must hold 1"),
    ("paper", ["attitude_controller.mapping.max_tilt_low_thrust=0.5"], "must be 0 \\(off\\) or >= mapping.max_tilt"),
    ("paper", ["disturbance_observer.fdo.gain_order=sideways"], "must be one of corrected, printed"),
    ("paper", ["plant.physics_substeps=0"], "physics_substeps"),
    ("paper", ["plant.duration_s=-1"], "duration_s"),
])
def test_bad_configuration_is_refused_with_the_rule(scenario, overrides, match):
    with pytest.raises(ParameterError, match=match):
        load_run_config(scenario, overrides)


def test_existing_run_directory_is_refused_and_left_untouched(tmp_path, capsys):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "keep.txt").write_text("earlier run")
    code = cli.main(["run", "--in-process", "--runs-dir", str(tmp_path), "--run-id", "taken", "--quiet"])
    assert code == 2 and "already exists" in capsys.readouterr().err
    assert [p.name for p in (tmp_path / "taken").iterdir()] == ["keep.txt"]


def test_in_process_run_writes_metrics_and_parameters(tmp_path):
    import json

    import yaml

    code = cli.main(["run", "--in-process", "--duration", "3", "--runs-dir", str(tmp_path), "--run-id", "r",
                     "--quiet"])
    assert code == 0
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["exit_status"] == "completed" and metrics["ticks"] == 1500
    assert set(metrics["tracking"]) == {"x", "y", "z", "phi", "theta", "psi"}
    assert metrics["real_time_factor"] > 0
    params = yaml.safe_load((tmp_path / "r" / "params.yaml").read_text())
    assert params["plant"]["ros__parameters"]["duration_s"] == 3.0  # what the run used
