# Plant node parameters: the paper's simulation scenario (Mahmoud & Maaruf, IEEE Access, Section IV).
# The nominal vehicle (model.*) and the cascade timing (timing.*) are shared by every node and live in
# the /** section of common.yaml; the plant's TRUE vehicle is that nominal model scaled by uncertainty.*.
# Sources: "paper" = the paper as printed; "notes" = the implementation notes; "chosen" = our choice.
plant:
  ros__parameters:
    duration_s: 15.0              # paper: Figs 3-7 run 0..15 s
    physics_substeps: 1           # chosen: one RK4 step per plant tick; notes sec. 9 found 1 step per 1 ms
                                  #   tick within ~1e-7 RMSE of a 1e-5 s step; to be confirmed by our study
    dynamics: paper               # chosen: the paper's eqs 1-8 (quad_plant.dynamics); 'rotorpy' flies RotorPy's
                                  #   Multirotor with this vehicle instead (docs/plant-models.md)
    rotor:                        # chosen: the paper's rotors are instantaneous (its speed limit is the shared
                                  #   model.rotor_speed_max in common.yaml, which the allocation needs too)
      time_constant_s: 0.0        # first-order rotor-speed lag tau [s]; 0 = the paper's instantaneous rotors;
                                  #   with dynamics: rotorpy it is RotorPy's motor time constant (the same
                                  #   equation; 0 or >= 1 ms there)
    rotorpy:                      # only with dynamics: rotorpy
      aero: true                  # chosen: RotorPy's rotor drag and inflow on (k_d, k_z matched to model.drag_* at hover)
      integrator: RK45            # chosen: RotorPy's default solve_ivp method ...
      rtol: 1.0e-3                #   ... and SciPy's default tolerances, which RotorPy keeps: one RK45 step per
      atol: 1.0e-6                #   tick meets them; tighter ones cost more and change little (docs/plant-models.md)
    # paper: "the initial condition of each of the quadrotor states is 0.001" (all 12 states)
    # order: x, y, z, vx, vy, vz, phi, theta, psi, phi_dot, theta_dot, psi_dot
    initial_state: [0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001]
    uncertainty:                  # the plant's true parameters = nominal x scale (controllers keep nominal)
      mass_scale: 1.0             # paper: its simulation states no parameter mismatch
      inertia_scale: 1.0          # paper: as above
      drag_scale: 1.0             # paper: as above
    disturbance:                  # D_i = amplitude_i sin(frequency_i t + phase_i), order x, y, z, phi, theta, psi
      amplitude: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]               # paper: D_i = 2 sin(0.8 t); m/s^2 (x,y,z), rad/s^2 (angles)
      frequency_rad_s: [0.8, 0.8, 0.8, 0.8, 0.8, 0.8]         # paper: 0.8 rad/s on every axis
      phase_rad: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]               # paper: no phase
    gust:                         # chosen: optional random multisine gust added to D (not in the paper)
      rms: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]                     # chosen: off, to reproduce the paper's scenario
      seed: 0                     # chosen: any fixed seed (irrelevant while rms is 0)
      components: 8               # chosen: 8 sinusoids per axis: a gust-like signal, still cheap to evaluate
      band_hz: [0.05, 1.0]        # chosen: slow gusts, 0.05-1 Hz, around the paper's 0.13 Hz sinusoid
    limits:                       # chosen: generous failure bounds, only to stop a diverged run early
      max_tilt_rad: 1.4           # chosen: ~80 deg tilt, far beyond the ~0.6 rad tilt commands of notes sec. 8
      max_abs_position_m: 50.0    # chosen: the paper's references stay within 1 m
      max_rate_rad_s: 50.0        # chosen: Euler-angle rate bound, far above a tracking flight's rates
      max_speed_m_s: 50.0         # chosen: the paper's references need about 1 m/s
    failsafe:                     # chosen: what the plant does when the command stops (docs/faults.md)
      deadline_s: 2.0             # chosen: wall clock; above the nodes' 1 s stall report, far above a tick
                                  #   on a loaded 2-core machine, below graph.input_timeout_s (5 s)
      realtime_deadline_s: 0.05   # chosen: real-time mode (nobody waits, the vehicle flies on the stale
                                  #   command meanwhile): 50 ms; with 0.2 s or 2 s a killed attitude node ended in tilt_limit
      hold_s: 0.05                # chosen: hold the last command 50 ms (sim time): held torques spin the
                                  #   vehicle up; 0.5 s of hold ended a run in tilt_limit (docs/faults.md)
      hover_s: 0.5                # chosen: then 0.5 s of level hover thrust m g, zero torques (which leave the
                                  #   paper's 2 rad/s^2 disturbance unopposed: about 0.25 rad of tilt); then node_lost
    noise:                        # chosen: sensor noise, not in the paper (its controllers see the exact state);
                                  #   off. White noise std and constant bias per channel (quad_plant/sensor_noise.py),
                                  #   added to what /quad/odom and /quad/imu carry; /quad/ground_truth then has the truth
      seed: 0
      odometry:
        position_std_m: [0.0, 0.0, 0.0]        # world x, y, z
        position_bias_m: [0.0, 0.0, 0.0]
        attitude_std_rad: [0.0, 0.0, 0.0]      # rotation about world x, y, z
        attitude_bias_rad: [0.0, 0.0, 0.0]
        velocity_std_m_s: [0.0, 0.0, 0.0]      # body x, y, z
        velocity_bias_m_s: [0.0, 0.0, 0.0]
        rate_std_rad_s: [0.0, 0.0, 0.0]        # body rates p, q, r
        rate_bias_rad_s: [0.0, 0.0, 0.0]
      imu:
        orientation_std_rad: [0.0, 0.0, 0.0]
        orientation_bias_rad: [0.0, 0.0, 0.0]
        angular_velocity_std_rad_s: [0.0, 0.0, 0.0]
        angular_velocity_bias_rad_s: [0.0, 0.0, 0.0]
        linear_acceleration_std_m_s2: [0.0, 0.0, 0.0]
        linear_acceleration_bias_m_s2: [0.0, 0.0, 0.0]
