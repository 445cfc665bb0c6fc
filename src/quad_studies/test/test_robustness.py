"""Tests of the robustness study's pieces (quad_studies.robustness) on tiny, short batches."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quad_bringup.graph_config import load_run_config
from quad_bringup.simulator import COMPLETED
from quad_plant.dynamics import LIMIT_STATUSES
from quad_studies.batch import AXES, BatchSpec, draw_members, simulate_batch
from quad_studies.robustness import MONTE_CARLO, SWEEPS, error_statistics, noise_spec, sweep_draws


@pytest.fixture(scope="module")
def config():
    return load_run_config("paper", ["plant.duration_s=2.6"])


@pytest.fixture(scope="module")
def batch_with_one_failure(config):
    """Five Monte Carlo members; member 3's disturbance is made 150x larger so that it breaks a limit."""
    draws = draw_members(config, MONTE_CARLO, size=5, seed=3)
    amplitude = draws.amplitude.copy()
    amplitude[:, 3] *= 150.0
    return simulate_batch(config, MONTE_CARLO, seed=3, draws=dataclasses.replace(draws, amplitude=amplitude))


def test_error_statistics_are_over_the_completed_members_only(batch_with_one_failure):
    result = batch_with_one_failure
    stats = error_statistics(result)
    assert result.status[3] in LIMIT_STATUSES and stats["completed"] == 4
    assert stats["success_rate"] == pytest.approx(0.8)
    assert stats["failures"] == {str(result.status[3]): 1}
    for axis in AXES:
        values = result.rmse[axis][[0, 1, 2, 4]]
        s = stats["rmse"][axis]
        assert s.median == pytest.approx(np.median(values))
        assert s.p90 == pytest.approx(np.percentile(values, 90)) and s.p95 == pytest.approx(np.percentile(values, 95))
        assert s.max == np.max(values)
        assert s.median <= s.p90 <= s.p95 <= s.max


def test_error_statistics_of_a_batch_where_nothing_completed(config):
    result = simulate_batch(config, BatchSpec(disturbance_amplitude_scale=(150.0, 150.0)), size=2, seed=0)
    stats = error_statistics(result)
    assert stats["completed"] == 0 and stats["success_rate"] == 0.0 and sum(stats["failures"].values()) == 2
    assert all(math.isnan(stats["rmse"][a].median) and math.isnan(stats["rmse"][a].max) for a in AXES)


@pytest.mark.parametrize("factor, field", [("mass", "mass_scale"), ("inertia", "inertia_scale")])
def test_a_parameter_sweep_changes_only_its_parameter(config, factor, field):
    levels = SWEEPS[factor][1]
    draws = sweep_draws(config, factor, levels)
    nominal = draw_members(config, BatchSpec(), len(levels), seed=0)
    np.testing.assert_array_equal(getattr(draws, field), np.asarray(levels))  # the configured scale is 1
    for other in ("amplitude", "frequency_rad_s", "phase_rad", "mass_scale", "inertia_scale", "initial_state"):
        if other != field:
            np.testing.assert_array_equal(getattr(draws, other), getattr(nominal, other))


def test_disturbance_sweeps_scale_every_axis(config):
    amplitude = sweep_draws(config, "disturbance_amplitude", [0.0, 2.0])
    np.testing.assert_array_equal(amplitude.amplitude, [[0.0, 4.0]] * 6)  # of the paper's 2 on each axis
    frequency = sweep_draws(config, "disturbance_frequency", [0.4, 3.0])
    np.testing.assert_array_equal(frequency.frequency_rad_s, [[0.4, 3.0]] * 6)
    np.testing.assert_array_equal(frequency.amplitude, [[2.0, 2.0]] * 6)


def test_the_nominal_level_of_a_sweep_flies_the_scenario(config):
    """Level 1 of the mass sweep is the unperturbed scenario: the same errors as a plain batch member."""
    sweep = simulate_batch(config, seed=0, draws=sweep_draws(config, "mass", [0.8, 1.0]))
    plain = simulate_batch(config, BatchSpec(), size=1, seed=0)
    assert list(sweep.status) == [COMPLETED, COMPLETED]
    for axis in AXES:
        assert sweep.rmse[axis][1] == pytest.approx(plain.rmse[axis][0], rel=1e-12)
    assert sweep.rmse["z"][0] != pytest.approx(plain.rmse["z"][0], rel=1e-3)  # 20 % lighter: z differs


@pytest.mark.parametrize("factor, levels, message", [
    ("noise", [1.0], "noise_spec"),
    ("wind", [1.0], "unknown sweep factor"),
    ("mass", [0.0, 1.0], "must be > 0"),
    ("disturbance_amplitude", [-1.0], "must be >= 0"),
    ("mass", [], "non-empty"),
    ("inertia", [float("nan")], "finite"),
])
def test_bad_sweeps_are_refused(config, factor, levels, message):
    with pytest.raises(ValueError, match=message):
        sweep_draws(config, factor, levels)


def test_noise_spec_scales_all_four_channel_groups():
    assert not noise_spec(0.0).has_noise and not noise_spec(0.0).sensor_noise(0).active
    doubled = noise_spec(2.0)
    assert doubled.sensor_noise(0).std == tuple(2.0 * v for v in MONTE_CARLO.sensor_noise(0).std)
    assert doubled.sensor_noise(0).std[:12] == (0.004,) * 3 + (0.002,) * 3 + (0.01,) * 3 + (0.004,) * 3
    assert doubled.mass_scale == (1.0, 1.0) and doubled.disturbance_frequency_rad_s is None
