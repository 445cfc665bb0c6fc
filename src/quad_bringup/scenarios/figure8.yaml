# A figure-8: a Lissajous curve with frequencies 1:2 on x:y (x_d = sin 0.5t, y_d = 0.5 sin t), flown at
# the start height with constant yaw, under the paper's disturbance D_i = 2 sin(0.8 t) (config/ defaults).
# It passes through the origin, where the vehicle starts, at t = 0; one loop takes 4 pi = 12.6 s.
plant:
  ros__parameters:
    duration_s: 15.0
reference:
  ros__parameters:
    trajectory:
      type: lissajous
    lissajous:
      center: [0.0, 0.0, 0.0, 0.0]           # x, y, z [m], psi [rad]
      amplitude: [1.0, 0.5, 0.0, 0.0]
      base_frequency_rad_s: 0.5
      frequency_ratio: [1.0, 2.0, 1.0, 1.0]
      phase_rad: [0.0, 0.0, 0.0, 0.0]
