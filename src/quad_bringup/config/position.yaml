position_controller:
  ros__parameters:
    controller: rbfnnbc  # the active law: one of the law sections below
    schedule: []  # scheduled changes 'T:name=value', e.g. '5.0:controller=...' (scenario files set these)
    rbfnnbc:                        # eqs (26)-(34)
      virtual_gain: [8.0, 8.0]      # Lambda_chi, Table 1
      error_gain: [16.0, 16.0]      # K, Table 1
      learning_rate: [0.02, 0.02]   # gamma, Table 1
      leakage: 0.01                 # tau, not stated
      centres: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]  # c_i, Table 1; network input (e, eps) is our choice
      width: 2.0                    # b_i, Table 1
    # Baselines (quad_position_ctrl/baselines.py; forms: implementation notes sec. 7), gains as (x, y).
    # Values marked "tuned" come from scripts/tune_baselines.py (docs/tuning.md: method, budget, before/after).
    # Tuned on the nominal paper scenario only: see the robustness check there before flying them off-nominal.
    ab:                             # adaptive backstepping after [40] (Labbadi & Cherkaoui 2019)
      c1: [7.038, 7.038]            # tuned (docs/tuning.md); start 3.227, notes sec. 7 (public re-implementation of [40])
      adaptation_rate: [0.1, 0.1]   # tuned (docs/tuning.md); start 0.1, notes sec. 7 (gamma of c2hat' = gamma e2^2)
      c2_initial: [20.0, 20.0]      # tuned (docs/tuning.md); start 10 (c2hat(0) not in [40]; notes sec. 9: 0 is badly detuned)
      c2_max: [50.0, 50.0]          # bound on c2hat (it only grows): ours
    ismc:                           # integral SMC after [45] (not identified; notes' standard form)
      k1: [8.0, 8.0]                # tuned (docs/tuning.md); start 4, notes sec. 7
      k2: [4.0, 4.0]                # notes sec. 7 starting gain
      k3: [4.0, 4.0]                # tuned (docs/tuning.md); start 8, notes sec. 7
      k4: [1.25, 1.25]              # tuned (docs/tuning.md); start 2.5, notes sec. 7 (the k3 s term carries the rest)
      boundary_layer: 0.05          # phi of sat(s/phi): notes sec. 7 range 0.02-0.05
    pid:                            # cascaded P -> velocity PID, PX4 multicopter position control style
      position_gain: [15.2, 15.2]   # tuned (docs/tuning.md); start 0.95, PX4 MPC_XY_P default
      velocity_gain: [14.4, 14.4]   # tuned (docs/tuning.md); start 1.8, PX4 MPC_XY_VEL_P_ACC default
      velocity_integral_gain: [6.4, 6.4]  # tuned (docs/tuning.md); start 0.4, PX4 MPC_XY_VEL_I_ACC default
      velocity_derivative_gain: [0.2, 0.2]  # PX4 MPC_XY_VEL_D_ACC default
      integral_limit: [5.0, 5.0]    # I clamp [m/s^2]: ours, above the 2 m/s^2 disturbance
