altitude_controller:
  ros__parameters:
    controller: adiftsmc  # the active law: one of the law sections below
    schedule: []  # scheduled changes 'T:name=value', e.g. '5.0:controller=...' (scenario files set these)
    adiftsmc:                       # eqs (12)-(17), corrected reading (docs/paper-notes.md)
      lambda_z: 50.0                # Table 1
      beta_z: 0.1                   # Table 1
      exponent_q: 3.0               # not stated: q/r = 3/5 (0 < q < r)
      exponent_r: 5.0
      adaptation_rates: [0.05, 0.02, 0.02]  # gamma_0..2, Table 1
      leakage: 0.01                 # tau, not stated
      gain_limits: [20.0, 20.0, 5.0]  # projection bounds, not in the paper (a2 winds up otherwise)
      initial_gains: [0.0, 0.0, 0.0]  # not stated
      boundary_layer: 0.05          # sat(S/0.05) in place of sgn(S): not in the paper (chattering)
      surface_reading: corrected    # "printed" = eq (12) as printed (undamped on the surface)
    # Baselines (quad_altitude_ctrl/baselines.py; forms: implementation notes sec. 7). Values marked
    # "tuned" come from scripts/tune_baselines.py (docs/tuning.md: method, budget, before/after).
    # Tuned on the nominal paper scenario only: see the robustness check there before flying them off-nominal.
    ab:                             # adaptive backstepping after [40] (Labbadi & Cherkaoui 2019)
      c1: 21.71                     # tuned (docs/tuning.md); start 3.227, notes sec. 7 (public re-implementation of [40])
      adaptation_rate: 0.1          # tuned (docs/tuning.md); start 0.1, notes sec. 7 (gamma of c2hat' = gamma e2^2)
      c2_initial: 40.0              # tuned (docs/tuning.md); start 10 (c2hat(0) not in [40]; notes sec. 9: 0 is badly detuned)
      c2_max: 50.0                  # bound on c2hat (it only grows): ours
    ismc:                           # integral SMC after [45] (not identified; notes' standard form)
      k1: 45.25                     # tuned (docs/tuning.md); start 4, notes sec. 7
      k2: 4.0                       # notes sec. 7 starting gain
      k3: 8.0                       # tuned (docs/tuning.md); start 8, notes sec. 7
      k4: 2.5                       # tuned (docs/tuning.md); start 2.5, notes sec. 7 (above the disturbance bound 2)
      boundary_layer: 0.05          # phi of sat(s/phi): notes sec. 7 range 0.02-0.05
    pid:                            # cascaded P -> velocity PID, PX4 multicopter position control style
      position_gain: 11.31          # tuned (docs/tuning.md); start 1.0, PX4 MPC_Z_P default
      velocity_gain: 64.0           # tuned (docs/tuning.md); start 4.0, PX4 MPC_Z_VEL_P_ACC default
      velocity_integral_gain: 32.0  # tuned (docs/tuning.md); start 2.0, PX4 MPC_Z_VEL_I_ACC default
      velocity_derivative_gain: 0.0  # PX4 MPC_Z_VEL_D_ACC default
      integral_limit: 5.0           # I clamp [m/s^2]: ours, above the 2 m/s^2 disturbance
