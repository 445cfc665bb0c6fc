# Reference generator parameters: the paper's desired signals (Section IV), with a prefilter on the steps.
# Each axis: critically damped 2nd-order prefilter on piecewise-constant steps (value i holds for
# t >= step_times[i]; before t = 0 the value is `initial` and the filter is at rest), plus
# sine_amplitude * sin(sine_frequency_rad_s * t + sine_phase_rad).
# Sources: "paper" = the paper as printed; "notes" = the implementation notes; "chosen" = our choice.
reference:
  ros__parameters:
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
