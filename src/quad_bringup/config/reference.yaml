# Reference generator parameters. trajectory.type chooses the reference (docs/trajectories.md); each type
# has its own parameters below, all stated (params.yaml records every value) and checked only while
# their type is chosen. The default, steps_sine, is the paper's desired signals (Section IV) with a
# prefilter on the steps: per axis a critically damped 2nd-order prefilter on piecewise-constant steps
# (value i holds for t >= step_times[i]; before t = 0 the value is `initial` and the filter is at rest),
# plus sine_amplitude * sin(sine_frequency_rad_s * t + sine_phase_rad).
# Sources: "paper" = the paper as printed; "notes" = the implementation notes; "chosen" = our choice.
reference:
  ros__parameters:
    trajectory:
      type: steps_sine               # paper: steps + sinusoids; or circle, lissajous, waypoints, csv
    prefilter:
      natural_frequency_rad_s: 2.0   # notes sec. 8: the paper's raw steps demand ~65 deg of tilt and the
                                     #   loop diverges; a critically damped prefilter at w = 2 rad/s worked
    x:
      step_times: [0.0, 4.0, 8.0]    # paper: x_d switches at t = 4 and t = 8
      step_values: [1.0, 0.8, 0.4]   # paper: x_d = 1, 0.8, 0.4 [m]
      initial: 0.0                   # chosen: filter starts at rest at 0 (the vehicle starts at 0.001 m)
      sine_amplitude: 0.0            # paper: x_d has no sinusoid
      sine_frequency_rad_s: 0.0
      sine_phase_rad: 0.0
    y:
      step_times: [0.0, 8.0]         # paper: y_d switches at t = 8
      step_values: [0.8, 0.3]        # paper: y_d = 0.8, 0.3 [m]
      initial: 0.0                   # chosen: as for x
      sine_amplitude: 0.0            # paper: y_d has no sinusoid
      sine_frequency_rad_s: 0.0
      sine_phase_rad: 0.0
    z:
      step_times: [0.0]              # paper: z_d has no steps (a single constant 0)
      step_values: [0.0]
      initial: 0.0
      sine_amplitude: 1.0            # paper: z_d = sin(t) [m]
      sine_frequency_rad_s: 1.0
      sine_phase_rad: 0.0
    psi:
      step_times: [0.0]              # paper: psi_d has no steps
      step_values: [0.0]
      initial: 0.0
      sine_amplitude: 1.0            # paper: psi_d = sin(0.8 t) [rad]
      sine_frequency_rad_s: 0.8
      sine_phase_rad: 0.0
    # The other types (chosen: values of a harmless example each, used only when their type is chosen).
    circle:                          # x = c_x + r cos(theta), y = c_y + r sin(theta), theta = rate t + phase
      center: [-1.0, 0.0, 0.0]       # [m]: with phase 0 the circle starts at the origin, where the vehicle is
      radius_m: 1.0
      angular_rate_rad_s: 0.5        # [rad/s]: one turn in 12.6 s, 0.25 m/s^2 centripetal
      phase_rad: 0.0
      yaw_rad: 0.0                   # constant psi_d
    lissajous:                       # a_d = c_a + A_a sin(n_a w t + phase_a), axes (x, y, z, psi)
      center: [0.0, 0.0, 0.0, 0.0]
      amplitude: [1.0, 0.5, 0.0, 0.0]        # [m, m, m, rad]
      base_frequency_rad_s: 0.5              # w
      frequency_ratio: [1.0, 2.0, 1.0, 1.0]  # n: 1:2 on x:y is the figure-8
      phase_rad: [0.0, 0.0, 0.0, 0.0]
    waypoints:                       # the vehicle passes each point at its time, at rest at the first and last
      time_s: [0.0, 5.0]
      x: [0.0, 0.0]
      y: [0.0, 0.0]
      z: [0.0, 0.0]
      psi: [0.0, 0.0]
      method: minimum_snap           # or minimum_jerk
    csv:
      file: ""                       # rows t, x, y, z, psi (quad run records the absolute path)
      method: minimum_jerk           # or minimum_snap
