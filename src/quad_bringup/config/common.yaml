# Values every node shares (ROS applies the /** section to every node).
/**:
  ros__parameters:
    model:
      # The paper takes its parameters from its reference [19] without listing them; these are the set
      # of the papers that share this exact model (Derafa et al. 2012; Labbadi and Cherkaoui 2019/2020).
      mass: 0.486               # m [kg]
      gravity: 9.81             # g [m/s^2]
      arm_length: 0.25          # l [m]
      inertia_x: 3.8278e-3      # Ix [kg m^2]
      inertia_y: 3.8278e-3      # Iy [kg m^2]
      inertia_z: 7.6566e-3      # Iz [kg m^2]
      rotor_inertia: 2.8385e-5  # Jr [kg m^2]
      thrust_factor: 2.9842e-5  # Kp [N s^2]; hover rotor speed about 200 rad/s
      drag_torque_factor: 3.2320e-7  # Cd [N m s^2]
      drag_x: 5.5670e-4         # K_ax [N s/m]
      drag_y: 5.5670e-4         # K_ay [N s/m]
      drag_z: 6.3540e-4         # K_az [N s/m]
      drag_roll: 5.5670e-4      # K_aphi [N m s^2]
      drag_pitch: 5.5670e-4     # K_atheta [N m s^2]
      drag_yaw: 6.3540e-4       # K_apsi [N m s^2]
      rotor_speed_max: 1000.0   # w_max [rad/s], chosen: the paper states no rotor limit; hover is ~200 rad/s,
                                #   so this allows ~25x hover thrust per rotor. The plant clips each w_i to
                                #   [0, w_max]; the attitude controller's allocation keeps its command inside
      drag_form: signed         # w|w| (opposes motion); "printed" uses w^2 as eqs (4)-(6) print it
    timing:
      # Fig. 2 cascade: plant, observer and attitude every tick; reference, altitude, position every
      # inner/outer ticks. Chosen from the rate study in docs/study-step-size.md.
      inner_rate_hz: 500.0
      outer_rate_hz: 100.0
    graph:
      mode: lockstep            # deterministic; "realtime" paces the plant by the wall clock
      nodes: [plant, reference, altitude_controller, position_controller, disturbance_observer,
              attitude_controller, scene, recorder]
      layout: per-node          # processes: per-node, composed, loops, vehicle or a layout file (quad run --layout)
      priority: 0               # SCHED_FIFO priority of the run's processes (quad run --priority); 0 = normal
      startup_timeout_s: 30.0   # wall clock: the graph must connect within this
      input_timeout_s: 5.0      # wall clock: a running tick's inputs must arrive within this
      summary_dir: ""           # set by scripts/quad run to runs/<id>/nodes
      rejection_limit: 10       # ticks in a row with only rejected input (or non-finite law output): lost
      realtime_input_deadline_s: 0.25  # real time: an input this stale (simulation time) is lost
      realtime_catch_up: false  # real time: run the ticks a late plant missed back to back (true) or skip them
      deadline_miss_s: 0.001    # a plant tick this late against the wall clock is a deadline miss (metrics.json)
      tracking:                 # the tracking verdict (quad_bringup/metrics.py): completed but beyond a bound
        settle_s: 2.0           #   after the settling window = status tracking_lost (exit code 3)
        max_position_error_m: [0.25, 0.25, 0.25]    # x, y, z
        max_attitude_error_rad: [0.3, 0.3, 0.3]     # phi, theta (vs the filtered set-point), psi
