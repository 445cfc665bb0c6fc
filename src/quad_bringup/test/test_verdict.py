"""The tracking verdict and the rotor metrics (quad_common.metrics), in the in-process run, the batch
and the run configuration; the oracle's allocation, telemetry and noise options. No ROS graph."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quad_bringup.graph_config import load_run_config
from quad_bringup.simulator import simulate
from quad_cli import cli
from quad_common.metrics import (
    COMPLETED,
    SIGNALS,
    TRACKING_LOST,
    TrackingBounds,
    compute_metrics,
    rotor_saturation,
    tracked_status,
    tracking_exceeded,
    tracking_verdict,
)
from quad_common.params import ParameterError
from quad_studies.batch import BatchSpec, simulate_batch

SHORT = ["plant.duration_s=2.6"]
# The verdict tests need a run whose z error after 2 s is known to pass 1-3 cm: the proposed scheme's with
# ADIFTSMC's Vz as printed (the hover-thrust estimate, paper-notes A8, takes most of that error away).
PRINTED_ALTITUDE = "altitude_controller.adiftsmc.hover_thrust_time_constant=0"


def flat_log(n=11, dt=0.5, **errors):
    """A signal log with zero references and the given per-axis actual values."""
    log = {name: np.zeros(n) for name in SIGNALS}
    log["t"] = np.arange(n) * dt
    for axis, values in errors.items():
        log[axis] = np.asarray(values, dtype=float)
    return log


def test_the_verdict_names_the_first_axis_beyond_its_bound_after_the_settling_window():
    bounds = TrackingBounds(2.0, (0.25, 0.25, 0.25, 0.3, 0.3, 0.3))
    x = np.zeros(11)
    x[1] = 5.0  # before the settling window (t = 0.5 s): does not count
    x[7] = 0.26  # t = 3.5 s
    psi = np.zeros(11)
    psi[6] = 0.31  # t = 3.0 s: first
    verdict = tracking_verdict(flat_log(x=x, psi=psi), bounds)
    assert verdict == {"axis": "psi", "time_s": 3.0, "error": pytest.approx(0.31), "bound": 0.3}
    assert tracked_status(COMPLETED, verdict) == (TRACKING_LOST, "psi error 0.31 rad beyond its bound 0.3 rad "
                                                                 "at t = 3.000 s")
    assert tracked_status("tilt_limit", verdict) == ("tilt_limit", "")  # a broken limit keeps its status
    assert tracking_verdict(flat_log(x=np.where(np.arange(11) == 7, 0.25, 0.0)), bounds) is None  # at the bound
    assert tracked_status(COMPLETED, None) == (COMPLETED, "")


def test_the_rule_works_tick_by_tick_on_batches():
    bounds = TrackingBounds(1.0, (0.1,) * 6)
    errors = [np.array([0.0, 0.2, -0.2])] + [np.zeros(3)] * 5
    assert [list(e) for e in tracking_exceeded(0.5, errors, bounds)][0] == [False, False, False]
    assert list(tracking_exceeded(1.5, errors, bounds)[0]) == [False, True, True]


def test_bounds_are_validated():
    with pytest.raises(ValueError, match="max_error"):
        TrackingBounds(2.0, (0.1,) * 5)
    with pytest.raises(ValueError, match="max_error"):
        TrackingBounds(2.0, (0.1, 0.1, 0.0, 0.1, 0.1, 0.1))
    with pytest.raises(ParameterError, match="graph.tracking.max_position_error_m"):
        load_run_config("paper", ["/**.graph.tracking.max_position_error_m=[0.1, -0.1, 0.1]"])
    values = load_run_config("paper").node("altitude_controller")
    assert TrackingBounds.from_params(values) == TrackingBounds(2.0, (0.25, 0.25, 0.25, 0.3, 0.3, 0.3))


def test_rotor_saturation_counts_ticks_at_either_limit():
    log = flat_log(n=5, dt=0.002)
    log["w1"] = np.array([0.0, 10.0, 1000.0, 999.9995, 500.0])
    log["w2"] = np.array([200.0] * 5)
    log["w3"] = np.array([0.0, 200.0, 200.0, 200.0, 200.0])
    log["w4"] = np.full(5, math.nan)  # no telemetry: counts nothing
    rotors = rotor_saturation(log, 1000.0)
    assert rotors["rotor_1"] == {"saturated_ticks": 3, "time_s": pytest.approx(0.006), "max_speed": 1000.0}
    assert rotors["rotor_2"]["saturated_ticks"] == 0 and rotors["rotor_3"]["saturated_ticks"] == 1
    assert rotors["rotor_4"]["saturated_ticks"] == 0 and math.isnan(rotors["rotor_4"]["max_speed"])
    assert rotors["any"] == {"saturated_ticks": 3, "time_s": pytest.approx(0.006)}  # ticks 0 (two rotors), 2, 3


def test_an_in_process_run_that_loses_track_exits_3_and_says_where(tmp_path, capsys):
    code = cli.main(["run", "--in-process", "--runs-dir", str(tmp_path), "--run-id", "lost", "--quiet",
                     "--duration", "2.6", "--set", "/**.graph.tracking.max_position_error_m=[0.25, 0.25, 0.01]",
                     "--set", PRINTED_ALTITUDE])
    metrics = json.loads((tmp_path / "lost" / "metrics.json").read_text())
    assert code == 3 and metrics["exit_status"] == TRACKING_LOST
    assert metrics["tracking_verdict"]["axis"] == "z" and metrics["tracking_verdict"]["time_s"] >= 2.0
    assert "z error" in metrics["detail"] and "tracking_lost" in capsys.readouterr().out
    assert metrics["rotors"]["any"]["saturated_ticks"] >= 0 and metrics["infeasible_commands"] == 0


def test_the_batch_judges_each_member_as_the_single_run_does():
    config = load_run_config("paper", [*SHORT, PRINTED_ALTITUDE,
                                       "/**.graph.tracking.max_position_error_m=[0.25, 0.25, 0.03]"])
    single = simulate(config, message_roundtrip=False)
    verdict = tracking_verdict(single.log, TrackingBounds.from_params(config.node("plant")))
    batch = simulate_batch(config, BatchSpec(), size=2, seed=0)
    assert verdict is not None and list(batch.status) == [TRACKING_LOST] * 2
    assert list(batch.lost_axis) == [verdict["axis"]] * 2 and batch.failure_time_s[0] == verdict["time_s"]
    assert batch.flown.all() and not batch.completed.any() and batch.success_rate == 0.0
    assert np.isfinite(batch.rmse["z"]).all()  # a member that lost track still has its statistics
    loose = simulate_batch(load_run_config("paper", SHORT), BatchSpec(), size=1, seed=0)
    assert list(loose.status) == [COMPLETED] and loose.lost_axis[0] == ""


def test_motor_lag_needs_the_observer_on_telemetry():
    with pytest.raises(ParameterError, match="torque_source") as err:
        load_run_config("paper", ["plant.rotor.time_constant_s=0.02"])
    assert "disturbance_observer" in str(err.value) and "time_constant_s" in str(err.value)
    load_run_config("paper", ["plant.rotor.time_constant_s=0.02", "disturbance_observer.torque_source=telemetry"])


def test_allocation_none_flies_the_plant_clipping_and_prioritized_stays_within_the_limits():
    """In-process, with a rotor limit low enough to bind: prioritized commands stay within it, none's
    do not (the plant clips them); the delivered torques then reach the observer."""
    tight = [*SHORT, "/**.model.rotor_speed_max=260.0"]
    runs = {a: simulate(load_run_config("paper", [*tight, f"attitude_controller.allocation={a}"]))
            for a in ("none", "prioritized")}
    from quad_common.model import QuadrotorParams, rotor_speeds_squared

    p = QuadrotorParams(rotor_speed_max=260.0)
    for allocation, result in runs.items():
        log = result.log
        n = np.array(rotor_speeds_squared(p, log["u1"], log["u2"], log["u3"], log["u4"]))
        beyond = np.count_nonzero((n < -1e-6 * 260.0**2) | (n > (1 + 1e-9) * 260.0**2))
        assert (beyond == 0) == (allocation == "prioritized"), (allocation, beyond)
        rotors = compute_metrics(log, rotor_speed_max=260.0)["rotors"]
        assert rotors["any"]["saturated_ticks"] > 0  # the limit binds in both
        assert np.nanmax([log[w] for w in ("w1", "w2", "w3", "w4")]) <= 260.0


def test_observer_torques_from_telemetry_equal_the_commanded_ones_when_they_are_delivered():
    base = load_run_config("paper", SHORT)
    telemetry = load_run_config("paper", [*SHORT, "disturbance_observer.torque_source=telemetry"])
    a, b = simulate(base).log, simulate(telemetry).log
    for axis in ("phi", "theta", "psi"):  # prioritized: the wrench is what the rotors deliver (round-off apart)
        assert np.max(np.abs(a[f"d_hat_{axis}"] - b[f"d_hat_{axis}"])) < 1e-6


def test_sensor_noise_reaches_the_controllers_but_not_the_logged_truth():
    noisy = load_run_config("paper", [*SHORT, "plant.noise.odometry.position_std_m=[0.002, 0.002, 0.002]",
                                      "plant.noise.odometry.rate_std_rad_s=[0.002, 0.002, 0.002]"])
    quiet, loud = simulate(load_run_config("paper", SHORT)).log, simulate(noisy).log
    assert np.array_equal(quiet["x"][:1], loud["x"][:1])  # the same true initial state is logged
    assert not np.array_equal(quiet["u2"], loud["u2"])  # the controllers saw the noise
    again = simulate(noisy).log
    assert all(np.array_equal(loud[k], again[k]) for k in SIGNALS)  # deterministic
