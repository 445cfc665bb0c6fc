"""Every scheme in-process on RotorPy's Multirotor (plant.dynamics: rotorpy) beside the paper model: what
docs/plant-models.md reports, on short runs.

* The paper scenario's start transient (Euler rates of several rad/s, which couple into the yaw Euler
  acceleration on a rigid body beyond the rotors' yaw authority): with the control allocation (the
  default: yaw given up first) the proposed scheme flies it on RotorPy; with the plant's clipping alone
  (allocation: none) it tumbles, and PID tumbles either way.
* Hovering under the paper's disturbance: every scheme completes on both, with the same position errors
  to within 3 % (0.3 % over 15 s; the attitude errors differ more: motor lag, no rotational drag).
* Sensor noise, motor lag and the observer's telemetry torques work on RotorPy as on the paper plant.
"""

from __future__ import annotations

import numpy as np
import pytest

from quad_bringup.graph_config import SCHEMES, load_run_config
from quad_bringup.simulator import COMPLETED, simulate
from quad_common.metrics import compute_metrics
from quad_plant.rotorpy_plant import RotorPyPlant

HOVER = ["reference.x.step_values=[0.0, 0.0, 0.0]", "reference.y.step_values=[0.0, 0.0]",
         "reference.z.sine_amplitude=0.0", "reference.psi.sine_amplitude=0.0"]


def test_the_allocation_carries_the_proposed_scheme_through_the_start_on_rotorpy():
    duration = ["plant.duration_s=2.0"]
    paper = simulate(load_run_config("paper", duration))
    allocated = simulate(load_run_config("rotorpy", duration))
    clipped = simulate(load_run_config("rotorpy", [*duration, "attitude_controller.allocation=none"]))
    assert paper.status == allocated.status == COMPLETED
    # Without the allocation it does not fly the start: with the printed laws it tumbled (tilt_limit at
    # 0.374 s); with the tilt against g or the bounded approach (paper-notes T15, P7) it stays in the air but
    # is metres off (measured max |e| after 1.5 s: x 1.4 m, z 2.4 m).
    clipped_errors = compute_metrics(clipped.log, settle_s=1.5)["tracking"]
    assert clipped.status == "tilt_limit" or max(clipped_errors[a]["max_abs"] for a in ("x", "y", "z")) > 0.5
    # Same start (same state, same first command), then the models part.
    for name in ("u1", "u2", "u3", "u4"):
        assert allocated.log[name][0] == paper.log[name][0]
    for name in ("x", "z", "phi", "theta", "psi"):
        assert allocated.log[name][:2] == pytest.approx(paper.log[name][:2], abs=1e-3)
    errors = compute_metrics(allocated.log, settle_s=1.5)["tracking"]
    assert max(errors[axis]["max_abs"] for axis in ("x", "y", "z")) < 0.1
    pid = simulate(load_run_config("rotorpy", duration, scheme="pid"))
    assert pid.status == "tilt_limit" and pid.end_time < 1.0


def test_hovering_under_the_papers_disturbance_matches_the_paper_model():
    overrides = ["plant.duration_s=1.5", *HOVER]
    for scheme in SCHEMES:
        paper = simulate(load_run_config("paper", overrides, scheme=scheme))
        rotorpy = simulate(load_run_config("rotorpy", overrides, scheme=scheme))
        assert paper.status == rotorpy.status == COMPLETED, scheme
        a, b = (compute_metrics(r.log, settle_s=0.5)["tracking"] for r in (paper, rotorpy))
        for axis in ("x", "y", "z"):
            assert b[axis]["rmse"] == pytest.approx(a[axis]["rmse"], rel=0.03), (scheme, axis)
        for axis in ("phi", "theta", "psi"):  # same order of magnitude, not the same value
            assert 0.2 < b[axis]["rmse"] / a[axis]["rmse"] < 5.0, (scheme, axis)
        assert not np.array_equal(paper.log["phi"], rotorpy.log["phi"])


def test_the_oracle_flies_the_plant_the_parameters_name():
    from quad_bringup.simulator import Cascade

    cascade = Cascade(load_run_config("rotorpy", ["plant.duration_s=0.1"]))
    assert isinstance(cascade.plant, RotorPyPlant)
    with pytest.raises(ValueError, match="batch simulator steps the paper model only"):
        from quad_studies.batch import simulate_batch

        simulate_batch(load_run_config("rotorpy", ["plant.duration_s=0.1"]), size=2)


def test_noise_and_the_rotor_telemetry_on_rotorpy():
    """Sensor noise reaches the controllers and not the plant's truth; the log's (and the telemetry's)
    rotor speeds are RotorPy's own, lagging towards the commands (the observer's torques with the rotorpy
    scenario's torque_source: telemetry)."""
    noise = ["plant.duration_s=0.3", "plant.noise.seed=1", "plant.noise.odometry.position_std_m=[0.002, 0.002, 0.002]"]
    quiet = simulate(load_run_config("rotorpy", ["plant.duration_s=0.3"]))
    noisy = simulate(load_run_config("rotorpy", noise))
    assert quiet.status == noisy.status == COMPLETED
    assert quiet.log["x"][0] == noisy.log["x"][0] and not np.array_equal(quiet.log["u1"], noisy.log["u1"])
    rotors = np.array([quiet.log[f"w{i}"] for i in range(1, 5)])
    assert np.all(rotors > 0.0) and np.ptp(rotors[0]) > 1.0  # spinning, and moving (lagging towards the commands)
