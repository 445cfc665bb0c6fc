"""Every scheme in-process on RotorPy's Multirotor (plant.dynamics: rotorpy) beside the paper model: what
docs/plant-models.md reports, on short runs.

* The paper scenario: every scheme completes on the paper model, and every scheme tumbles on RotorPy
  within its first 2 s (the start transient's roll and pitch rates, several rad/s, couple into the yaw
  Euler acceleration on a rigid body, beyond the rotors' yaw authority; the motor lag adds to it).
* Hovering under the paper's disturbance: every scheme completes on both, with the same position errors
  to within 3 % (0.2 % over 15 s; the attitude errors differ more: motor lag, no rotational drag).
"""

from __future__ import annotations

import numpy as np
import pytest

from quad_bringup.graph_config import SCHEMES, load_run_config
from quad_bringup.metrics import compute_metrics
from quad_bringup.simulator import COMPLETED, simulate
from quad_plant.rotorpy_plant import RotorPyPlant

HOVER = ["reference.x.step_values=[0.0, 0.0, 0.0]", "reference.y.step_values=[0.0, 0.0]",
         "reference.z.sine_amplitude=0.0", "reference.psi.sine_amplitude=0.0"]


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_the_paper_scenario_tumbles_rotorpy_with_every_scheme(scheme):
    duration = ["plant.duration_s=2.0"]
    paper = simulate(load_run_config("paper", duration, scheme=scheme))
    config = load_run_config("rotorpy", duration, scheme=scheme)
    rotorpy = simulate(config)
    assert paper.status == COMPLETED
    assert rotorpy.status == "tilt_limit" and rotorpy.end_time < 2.0
    # Same start (same state, same first command), then the models part (the motor lag first).
    for name in ("u1", "u2", "u3", "u4"):
        assert rotorpy.log[name][0] == paper.log[name][0]
    for name in ("x", "z", "phi", "theta", "psi"):
        assert rotorpy.log[name][:2] == pytest.approx(paper.log[name][:2], abs=1e-3)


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
        from quad_bringup.batch import simulate_batch

        simulate_batch(load_run_config("rotorpy", ["plant.duration_s=0.1"]), size=2)
