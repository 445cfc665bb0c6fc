"""Tests of the sensor noise model (quad_plant.sensor_noise) and its parameters: counter-based draws,
statistics, how it is applied to odometry and IMU, covariances, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_bringup.graph_config import load_run_config
from quad_common.frames import VehicleState, quaternion_to_euler, state_to_odometry
from quad_common.params import ParameterError
from quad_plant.params import noise_from_params
from quad_plant.sensor_noise import CHANNELS, SensorNoise, standard_normals

TRUE = VehicleState(1.0, -2.0, 3.0, 0.4, -0.2, 0.1, 0.05, -0.1, 0.7, 0.3, -0.2, 0.1)
FULL = SensorNoise.from_groups(
    7, position_std=[0.01] * 3, position_bias=[0.1, 0.0, -0.1], attitude_std=[0.002] * 3, velocity_std=[0.02] * 3,
    rate_std=[0.003] * 3, rate_bias=[0.0, 0.01, 0.0], imu_orientation_std=[0.004] * 3,
    imu_angular_velocity_std=[0.005] * 3, imu_linear_acceleration_std=[0.1] * 3)


def test_a_draw_depends_only_on_seed_member_tick_and_channel():
    a = standard_normals(3, 0, 1234)
    assert np.array_equal(a, standard_normals(3, 0, 1234))  # no hidden stream state
    standard_normals(3, 0, 99)  # other draws in between change nothing
    assert np.array_equal(a, standard_normals(3, 0, 1234))
    assert not np.array_equal(a, standard_normals(4, 0, 1234))
    assert not np.array_equal(a, standard_normals(3, 1, 1234))
    assert not np.array_equal(a, standard_normals(3, 0, 1235))
    members = standard_normals(3, np.arange(6, dtype=np.uint64), 1234)
    assert members.shape == (CHANNELS, 6) and np.array_equal(members[:, 0], a)
    assert np.array_equal(members[:, 4], standard_normals(3, 4, 1234))
    # A channel's value does not depend on which other channels are on.
    only_position = SensorNoise.from_groups(3, position_std=[1.0] * 3)
    assert only_position.errors(1234)[:3] == tuple(a[:3])


def test_the_draws_are_standard_normal_and_uncorrelated():
    z = np.array([standard_normals(11, 0, k) for k in range(30000)])  # (ticks, channels)
    assert abs(z.mean()) < 0.01 and z.std() == pytest.approx(1.0, abs=0.01)
    assert abs(np.mean(z**4) - 3.0) < 0.1  # Gaussian kurtosis
    assert np.max(np.abs(np.corrcoef(z.T) - np.eye(CHANNELS))) < 0.03  # channels independent
    assert abs(np.corrcoef(z[:-1, 0], z[1:, 0])[0, 1]) < 0.03  # white in time


def test_errors_are_bias_plus_std_times_the_draw_per_channel():
    errors = np.array([FULL.errors(k) for k in range(20000)])
    assert np.allclose(errors.mean(axis=0), FULL.bias, atol=4 * np.array(FULL.std) / math.sqrt(20000) + 1e-12)
    assert np.allclose(errors.std(axis=0), FULL.std, rtol=0.03)
    assert SensorNoise().errors(5) == (0.0,) * CHANNELS and not SensorNoise().active and FULL.active


def test_the_odometry_carries_the_noise_in_its_own_frames():
    fields = state_to_odometry(TRUE)
    errors = FULL.errors(42)
    noisy = FULL.odometry(fields, errors)
    assert noisy.position == tuple(p + e for p, e in zip(fields.position, errors[0:3]))
    assert noisy.linear_body == tuple(v + e for v, e in zip(fields.linear_body, errors[6:9]))
    assert noisy.angular_body == tuple(w + e for w, e in zip(fields.angular_body, errors[9:12]))
    assert math.fsum(q * q for q in noisy.orientation) == pytest.approx(1.0, abs=1e-15)
    # The attitude error is a rotation by about |(roll, pitch, yaw) error|.
    dot = abs(sum(a * b for a, b in zip(noisy.orientation, fields.orientation)))
    assert 2.0 * math.acos(min(dot, 1.0)) == pytest.approx(math.hypot(*errors[3:6]), rel=1e-3)
    # A yaw-only error about the world z axis changes yaw and nothing else.
    yaw_only = SensorNoise.from_groups(0, attitude_bias=[0.0, 0.0, 0.05])
    level = state_to_odometry(TRUE._replace(phi=0.0, theta=0.0))
    phi, theta, psi = quaternion_to_euler(*yaw_only.odometry(level, yaw_only.errors(0)).orientation)
    assert (phi, theta) == pytest.approx((0.0, 0.0), abs=1e-15) and psi == pytest.approx(TRUE.psi + 0.05)


def test_the_imu_channels_are_their_own():
    fields = state_to_odometry(TRUE)
    errors = FULL.errors(7)
    orientation, rates, force = FULL.imu(fields.orientation, fields.angular_body, (0.1, 0.2, 9.8), errors)
    assert rates == tuple(w + e for w, e in zip(fields.angular_body, errors[15:18]))
    assert force == tuple(f + e for f, e in zip((0.1, 0.2, 9.8), errors[18:21]))
    assert orientation != FULL.odometry(fields, errors).orientation  # not the odometry's attitude error


def test_covariances_carry_the_variances_rep145_style():
    pose, twist = FULL.odometry_covariance()
    assert len(pose) == len(twist) == 36
    assert [pose[7 * i] for i in range(6)] == pytest.approx([1e-4] * 3 + [4e-6] * 3)
    assert [twist[7 * i] for i in range(6)] == pytest.approx([4e-4] * 3 + [9e-6] * 3)
    assert sum(pose) == pytest.approx(sum(pose[7 * i] for i in range(6)))  # diagonal only
    orientation, rates, accel = FULL.imu_covariance()
    assert [orientation[4 * i] for i in range(3)] == pytest.approx([1.6e-5] * 3) and accel[8] == pytest.approx(0.01)


def test_bad_models_are_refused():
    with pytest.raises(ValueError, match="std must be >= 0"):
        SensorNoise(std=(-0.1,) + (0.0,) * (CHANNELS - 1))
    with pytest.raises(ValueError, match="finite"):
        SensorNoise(bias=(math.nan,) * CHANNELS)
    with pytest.raises(ValueError, match="unknown noise group"):
        SensorNoise.from_groups(0, altitude_std=[0.1] * 3)
    with pytest.raises(ValueError, match="seed"):
        SensorNoise(seed=-1)


def test_noise_parameters_are_validated_and_built():
    config = load_run_config("paper", ["plant.noise.seed=5", "plant.noise.odometry.rate_std_rad_s=[0.01, 0.02, 0.03]",
                                       "plant.noise.imu.linear_acceleration_bias_m_s2=[0.0, 0.0, 0.2]"])
    noise = noise_from_params(config.node("plant"))
    assert noise.seed == 5 and noise.std[9:12] == (0.01, 0.02, 0.03) and noise.bias[18:21] == (0.0, 0.0, 0.2)
    assert not noise_from_params(load_run_config("paper").node("plant")).active  # off by default
    for bad, rule in (("plant.noise.odometry.position_std_m=[-0.1, 0.0, 0.0]", "[0.0, 10.0]"),
                      ("plant.noise.odometry.attitude_bias_rad=[0.0, 0.0, 0.6]", "[-0.5, 0.5]"),
                      ("plant.noise.imu.angular_velocity_std_rad_s=[0.1, 0.1]", "3 elements")):
        with pytest.raises(ParameterError, match="plant") as err:
            load_run_config("paper", [bad])
        assert bad.split("=")[0].removeprefix("plant.") in str(err.value) and rule in str(err.value)
