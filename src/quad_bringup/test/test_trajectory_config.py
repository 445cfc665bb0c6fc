"""Trajectories in the run configuration: the shipped scenarios, the cross-node feasibility rule, paths."""

from __future__ import annotations

import pytest

from quad_bringup.graph_config import ParameterLayer, load_run_config, with_layer
from quad_bringup.simulator import simulate
from quad_common.params import ParameterError
from quad_reference.params import reference_from_params
from quad_reference.periodic import Lissajous
from quad_reference.polynomial import TimedTrajectory

FAST_CIRCLE = ["reference.circle.angular_rate_rad_s=3.0", "reference.trajectory.type=circle"]


def test_the_shipped_trajectory_scenarios_load_and_fly():
    for name, cls in (("figure8", Lissajous), ("tour", TimedTrajectory)):
        config = load_run_config(name, ["plant.duration_s=0.5"])
        assert isinstance(reference_from_params(config.node("reference")), cls)
        result = simulate(config)
        assert result.status == "completed" and result.ticks == 250
        # the controllers were given this trajectory
        assert result.log["x_d"][-1] == pytest.approx(reference_from_params(config.node("reference")).evaluate(
            result.log["t"][-1]).x, abs=0.0)


def test_a_trajectory_beyond_the_tilt_limit_is_refused_before_anything_starts():
    with pytest.raises(ParameterError) as err:
        load_run_config("paper", FAST_CIRCLE)
    assert err.value.node == "reference" and err.value.param == "trajectory.type"
    assert "(circle) needs 0.7424 rad of tilt" in str(err.value) and "mapping.max_tilt = 0.6" in str(err.value)
    # the rule reads the attitude controller's limit: a larger one lets the same trajectory through
    load_run_config("paper", ["attitude_controller.mapping.max_tilt=0.8", *FAST_CIRCLE])


def test_the_plants_failure_limits_and_true_mass_enter_the_rule():
    with pytest.raises(ParameterError, match="limits.max_speed_m_s = 0.4"):
        load_run_config("figure8", ["plant.limits.max_speed_m_s=0.4"])
    with pytest.raises(ParameterError, match="N of thrust"):
        load_run_config("figure8", ["plant.uncertainty.mass_scale=10.0", "/**.model.rotor_speed_max=300.0"])


def test_a_layer_is_validated_as_a_whole_and_by_the_run_rules():
    base = load_run_config("paper")
    waypoints = {"trajectory.type": "waypoints", "waypoints.time_s": [0.0, 2.0, 4.0], "waypoints.x": [0.0, 0.5, 0.0],
                 "waypoints.y": [0.0, 0.0, 0.0], "waypoints.z": [0.0, 0.2, 0.0], "waypoints.psi": [0.0, 0.0, 0.0]}
    config = with_layer(base, ParameterLayer("test layer", {"reference": waypoints}))
    assert config.node("reference")["waypoints.x"] == [0.0, 0.5, 0.0]
    assert base.node("reference")["trajectory.type"] == "steps_sine"
    same = load_run_config("paper", layers=(ParameterLayer("test layer", {"reference": waypoints}),))
    assert same.values == config.values
    with pytest.raises(ParameterError) as err:
        with_layer(base, ParameterLayer("test layer", {"reference": {**waypoints, "waypoints.x": [0.0, 5.0, 0.0]}}))
    assert "test layer" in str(err.value) and "tilt" in str(err.value)
    with pytest.raises(ParameterError, match="unknown node section 'planet'"):
        with_layer(base, ParameterLayer("test layer", {"planet": {}}))


def test_a_relative_csv_path_is_recorded_absolute(tmp_path, monkeypatch):
    (tmp_path / "path.csv").write_text("t,x,y,z,psi\n0,0,0,0,0\n2,0.3,0.1,0.2,0\n4,0,0,0,0\n")
    monkeypatch.chdir(tmp_path)
    config = load_run_config("paper", ["reference.csv.file=path.csv", "reference.trajectory.type=csv",
                                       "plant.duration_s=4.0"])
    assert config.node("reference")["csv.file"] == str(tmp_path / "path.csv")
    assert "file: " + str(tmp_path / "path.csv") in config.dump()
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0,0,0,0\n1,0,0,0\n")
    with pytest.raises(ParameterError) as err:
        load_run_config("paper", ["reference.csv.file=bad.csv", "reference.trajectory.type=csv"])
    assert err.value.param == "csv.file" and "bad.csv line 2: expected 5 comma-separated numbers" in str(err.value)
