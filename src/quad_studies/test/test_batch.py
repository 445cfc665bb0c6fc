"""Tests of the Monte Carlo batch simulator (quad_studies.batch).

Short runs (3 s, settling window 2 s) keep the file fast; the batch steps the same Cascade as the
single-run path, so agreement on a short run checks the composition, not the long-run behaviour.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quad_bringup.graph_config import load_run_config
from quad_bringup.simulator import COMPLETED, Cascade, simulate
from quad_common.mathops import ARRAY
from quad_common.metrics import compute_metrics
from quad_plant.dynamics import LIMIT_STATUSES
from quad_studies.batch import (
    AXES,
    OBSERVER_AXES,
    BatchSpec,
    batch_plant,
    draw_members,
    simulate_batch,
)

DURATION = ["plant.duration_s=3.0"]
RANDOM = BatchSpec.paper_monte_carlo(initial_position_offset_m=(-0.05, 0.05))


@pytest.fixture(scope="module")
def config():
    return load_run_config("paper", DURATION)


@pytest.fixture(scope="module")
def random_batch(config):
    return simulate_batch(config, RANDOM, size=3, seed=11)


@pytest.fixture(scope="module")
def paper_batch(config):
    """Two members, no randomisation: both fly the configured scenario."""
    return simulate_batch(config, BatchSpec(), size=2, seed=0)


def _assert_same(a, b):
    assert list(a.status) == list(b.status)
    np.testing.assert_array_equal(a.failure_time_s, b.failure_time_s)
    for axis in AXES:
        np.testing.assert_array_equal(a.rmse[axis], b.rmse[axis])
        np.testing.assert_array_equal(a.max_abs[axis], b.max_abs[axis])
    for axis in OBSERVER_AXES:
        np.testing.assert_array_equal(a.observer_rmse[axis], b.observer_rmse[axis])


def test_size_one_without_randomisation_reproduces_the_scalar_run(config, paper_batch):
    # The scalar run without the message round trip: the batch path has none. What is left is math vs
    # NumPy round-off (sin, cos, pow differ in the last bit), amplified by the closed loop over 3 s;
    # measured about 4e-13 relative, hence the 1e-9 bound.
    scalar = compute_metrics(simulate(config, message_roundtrip=False).log)
    batch = simulate_batch(config, BatchSpec(), size=1, seed=0)
    for axis in AXES:  # a member does not depend on the batch size
        assert paper_batch.rmse[axis][0] == paper_batch.rmse[axis][1]
        assert paper_batch.rmse[axis][0] == pytest.approx(batch.rmse[axis][0], rel=1e-12, abs=0.0)
    assert list(batch.status) == [COMPLETED]
    assert math.isnan(batch.failure_time_s[0])
    assert batch.samples == 500  # t_k in [2, 3) at 500 Hz
    for axis in AXES:
        assert batch.rmse[axis][0] == pytest.approx(scalar["tracking"][axis]["rmse"], rel=1e-9, abs=0.0)
        assert batch.max_abs[axis][0] == pytest.approx(scalar["tracking"][axis]["max_abs"], rel=1e-9, abs=0.0)
    for axis in OBSERVER_AXES:
        assert batch.observer_rmse[axis][0] == pytest.approx(scalar["observer"][axis]["rmse"], rel=1e-9)


def test_default_spec_draws_exactly_the_configured_scenario(config):
    d = draw_members(config, BatchSpec(), size=4, seed=123)
    plant = config.node("plant")
    np.testing.assert_array_equal(d.amplitude, np.repeat(np.array(plant["disturbance.amplitude"])[:, None], 4, 1))
    np.testing.assert_array_equal(d.frequency_rad_s[:, 2], plant["disturbance.frequency_rad_s"])
    np.testing.assert_array_equal(d.phase_rad[:, 3], plant["disturbance.phase_rad"])
    np.testing.assert_array_equal(d.mass_scale, 1.0)
    np.testing.assert_array_equal(d.inertia_scale, 1.0)
    np.testing.assert_array_equal(d.initial_state[:, 1], plant["initial_state"])


def test_draws_respect_the_ranges(config):
    d = draw_members(config, RANDOM, size=50, seed=5)
    assert np.all((d.amplitude >= 1.0) & (d.amplitude <= 3.0))  # 2 x [0.5, 1.5]
    assert np.all((d.frequency_rad_s >= 0.4) & (d.frequency_rad_s <= 1.6))
    assert np.all((d.phase_rad >= 0.0) & (d.phase_rad < 2.0 * math.pi))
    assert np.all((d.mass_scale >= 0.7) & (d.mass_scale <= 1.3))
    assert np.all((d.inertia_scale >= 0.7) & (d.inertia_scale <= 1.3))
    assert np.all(np.abs(d.initial_state[:3] - 0.001) <= 0.05 + 1e-15)
    np.testing.assert_array_equal(d.initial_state[3:], 0.001)  # no attitude offset asked for
    assert len(np.unique(d.mass_scale)) == 50


def test_a_randomised_member_flies_exactly_its_drawn_values(config, random_batch):
    """Member m of a randomised batch is the scalar run configured with m's drawn values (disturbance
    amplitude, frequency and phase per axis, mass and inertia scales, initial state): the draws are what
    the plant flies, nothing is drawn twice or applied to the wrong axis. Same bound as the unrandomised
    case above (math vs NumPy round-off)."""
    spec = dataclasses.replace(RANDOM, initial_attitude_offset_rad=(-0.05, 0.05))
    batch = simulate_batch(config, spec, size=2, seed=11)
    d = batch.draws
    for m in range(2):
        overrides = [f"plant.disturbance.{name}={[float(v) for v in values[:, m]]}" for name, values in
                     (("amplitude", d.amplitude), ("frequency_rad_s", d.frequency_rad_s), ("phase_rad", d.phase_rad))]
        overrides += [f"plant.uncertainty.mass_scale={float(d.mass_scale[m])}",
                      f"plant.uncertainty.inertia_scale={float(d.inertia_scale[m])}",
                      f"plant.initial_state={[float(v) for v in d.initial_state[:, m]]}"]
        scalar = compute_metrics(simulate(load_run_config("paper", DURATION + overrides), message_roundtrip=False).log)
        for axis in AXES:
            assert batch.rmse[axis][m] == pytest.approx(scalar["tracking"][axis]["rmse"], rel=1e-9, abs=0.0)
    # The attitude offsets land on phi, theta, psi; velocities and rates keep the configured 0.001.
    assert np.all(d.initial_state[6:9] != 0.001)
    assert np.all(d.initial_state[3:6] == 0.001) and np.all(d.initial_state[9:] == 0.001)


def test_same_seed_reproduces_exactly(config, random_batch):
    again = simulate_batch(config, RANDOM, size=3, seed=11)
    _assert_same(random_batch, again)


def test_members_and_seeds_differ(config, random_batch):
    assert list(random_batch.status) == [COMPLETED] * 3
    other = simulate_batch(config, RANDOM, size=3, seed=12)
    for axis in AXES:
        assert len(np.unique(random_batch.rmse[axis])) == 3  # members differ from each other
        assert np.all(random_batch.rmse[axis] != other.rmse[axis])  # and from another seed's


def test_a_member_does_not_depend_on_the_batch_it_is_in(config, random_batch):
    alone = simulate_batch(config, RANDOM, size=1, seed=11, first_member=2)
    for axis in AXES:
        # Equal to round-off (NumPy may take another SIMD path for another array length); bitwise here.
        assert alone.rmse[axis][0] == pytest.approx(random_batch.rmse[axis][2], rel=1e-12, abs=0.0)


def test_a_diverging_member_fails_by_name_and_does_not_poison_the_others(config, random_batch):
    draws = draw_members(config, RANDOM, size=3, seed=11)
    amplitude = draws.amplitude.copy()
    amplitude[:, 1] *= 100.0  # member 1: D = 100 to 300 m/s^2, rad/s^2
    bad = simulate_batch(config, RANDOM, seed=11, draws=dataclasses.replace(draws, amplitude=amplitude))
    good = random_batch  # the same members without the change
    assert bad.status[1] in LIMIT_STATUSES
    assert list(bad.status[[0, 2]]) == [COMPLETED, COMPLETED]
    assert 0.0 < bad.failure_time_s[1] <= 3.0
    assert np.isnan(bad.failure_time_s[[0, 2]]).all()
    assert bad.n_failed == 1 and bad.failure_counts() == {str(bad.status[1]): 1}
    assert bad.success_rate == pytest.approx(2.0 / 3.0)
    for axis in AXES:
        assert math.isnan(bad.rmse[axis][1]) and math.isnan(bad.max_abs[axis][1])
        np.testing.assert_array_equal(bad.rmse[axis][[0, 2]], good.rmse[axis][[0, 2]])
    summary = bad.summary()
    assert summary["completed"] == 2
    assert summary["tracking"]["x"]["rmse_max"] == pytest.approx(np.max(good.rmse["x"][[0, 2]]))


def test_every_member_failing_stops_the_loop_early(config):
    spec = BatchSpec(disturbance_amplitude_scale=(100.0, 100.0))
    result = simulate_batch(config, spec, size=2, seed=0)
    assert set(result.status) <= set(LIMIT_STATUSES)
    assert result.ticks < 1500
    assert np.nanmax(result.failure_time_s) == pytest.approx(result.ticks / 500.0)
    assert result.summary()["completed"] == 0


def test_sensor_noise_changes_the_flight_independently_per_member(config, paper_batch):
    quiet = paper_batch
    noisy_spec = BatchSpec(noise_position_m=0.005, noise_velocity_m_s=0.01, noise_angle_rad=0.002,
                           noise_rate_rad_s=0.01)
    noisy = simulate_batch(config, noisy_spec, size=2, seed=4)
    assert noisy.flown.all()  # to the end (at 2.5 times the study's noise, yaw may lose track: a verdict)
    for axis in AXES:
        assert np.all(noisy.rmse[axis] != quiet.rmse[axis])
        assert quiet.rmse[axis][0] == quiet.rmse[axis][1]  # no randomisation: identical members
        assert noisy.rmse[axis][0] != noisy.rmse[axis][1]  # independent noise per member
    _assert_same(noisy, simulate_batch(config, noisy_spec, size=2, seed=4))


def test_measurement_noise_is_added_to_the_measurement_not_the_plant(config):
    """The batch uses the plant node's noise model (quad_plant.sensor_noise) on the odometry it would send:
    world position, body velocity, attitude, body rates; each member its own counter-based draws."""
    spec = BatchSpec(noise_position_m=0.01, noise_velocity_m_s=0.02, noise_angle_rad=0.003, noise_rate_rad_s=0.05)
    size = 400
    plant = batch_plant(config, draw_members(config, BatchSpec(), size=size, seed=0))
    cascade = Cascade(config, ops=ARRAY, plant=plant, message_roundtrip=False, noise=spec.sensor_noise(9),
                      noise_member=np.arange(size, dtype=np.uint64))
    true = [v.copy() for v in plant.state]
    position, speed = [], []
    for tick in range(40):
        cascade.tick = tick
        measured, truth = cascade.measure()
        for a, b in zip(truth, true):
            np.testing.assert_array_equal(a, b)  # the log's state is the truth
        position.append(np.stack(measured[:3]) - np.stack(true[:3]))
        speed.append(np.linalg.norm(np.stack(measured[3:6]) - np.stack(true[3:6]), axis=0))
    for v, t in zip(plant.state, true):
        np.testing.assert_array_equal(v, t)  # the plant state is untouched
    position = np.stack(position)  # (ticks, 3, B)
    assert np.std(position) == pytest.approx(0.01, rel=0.03) and abs(np.mean(position)) < 3e-4
    # A body-frame velocity error of std s per axis has the world-frame norm of a chi with 3 dof: mean ~1.596 s.
    assert np.mean(speed) == pytest.approx(1.596 * 0.02, rel=0.03)
    assert np.all(position[0, 0] != position[1, 0])  # fresh noise every tick
    assert np.all(position[0, 0, :-1] != position[0, 0, 1:])  # and for every member


@pytest.mark.parametrize("changes", [
    {"mass_scale": (1.2, 1.1)},
    {"mass_scale": (0.0, 1.0)},
    {"disturbance_amplitude_scale": (-1.0, 1.0)},
    {"disturbance_frequency_rad_s": (1.0,)},
    {"noise_angle_rad": -0.1},
    {"initial_position_offset_m": (0.0, math.inf)},
])
def test_invalid_specs_are_rejected(changes):
    with pytest.raises(ValueError):
        BatchSpec(**changes)


def test_members_flown_on_worker_processes_equal_one_batch(config, random_batch):
    """processes=2 splits the members into two batches flown in forked workers and joins them: the same
    members, statuses and figures as the one batch (this split gives the same bits; in general equal up to
    the round-off of another array length), draws included."""
    split = simulate_batch(config, RANDOM, size=3, seed=11, processes=2)
    assert split.size == 3 and split.first_member == 0
    np.testing.assert_array_equal(split.draws.initial_state, random_batch.draws.initial_state)
    assert list(split.status) == list(random_batch.status)
    for axis in AXES:
        np.testing.assert_allclose(split.rmse[axis], random_batch.rmse[axis], rtol=1e-12, atol=0.0)
    for axis in OBSERVER_AXES:
        np.testing.assert_allclose(split.observer_max_abs[axis], random_batch.observer_max_abs[axis], rtol=1e-12)
