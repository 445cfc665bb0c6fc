# The paper's scenario (paper.yaml) with sensor noise on what the plant publishes (not in the paper,
# whose controllers see the exact state): white noise of about a motion-capture fix and a MEMS IMU with
# its attitude estimator, the levels of the robustness study's Monte Carlo (docs/robustness.md), no bias.
# The odometry then is a measurement and /quad/ground_truth carries the true state for the metrics.
plant:
  ros__parameters:
    duration_s: 15.0
    noise:
      seed: 0
      odometry:
        position_std_m: [0.002, 0.002, 0.002]
        velocity_std_m_s: [0.005, 0.005, 0.005]
        attitude_std_rad: [0.001, 0.001, 0.001]
        rate_std_rad_s: [0.002, 0.002, 0.002]
      imu:
        orientation_std_rad: [0.001, 0.001, 0.001]
        angular_velocity_std_rad_s: [0.002, 0.002, 0.002]
        linear_acceleration_std_m_s2: [0.05, 0.05, 0.05]
