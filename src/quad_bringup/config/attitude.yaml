attitude_controller:
  ros__parameters:
    controller: nftsmc  # the active law: one of the law sections below
    schedule: []  # scheduled changes 'T:name=value', e.g. '5.0:controller=...' (scenario files set these)
    nftsmc:                         # eqs (42)-(47), one -mu1 (docs/paper-notes.md)
      rho: [5.0, 5.0, 8.0]          # Table 1
      lam: [1.0, 1.0, 1.0]          # Lambda, Table 1
      exponent_q: 2.0               # Table 1
      exponent_r: 1.6666666666666667  # 5/3, Table 1
      reaching_gain: [10.0, 10.0, 10.0]   # K, not stated
      terminal_gain: [10.0, 10.0, 10.0]   # Upsilon, not stated
      compensation: corrected       # "printed" = eqs (45)+(46) as printed: mu1 cancels
      singular_term_epsilon: 0.0    # 0 drops (45)'s |e'|^(1-r) e term, singular at e' = 0
    mapping:                        # eqs (9)-(11) limits, not in the paper (raw steps diverge)
      vz_min: -7.848                # -0.8 g: keeps Vz + g > 0
      vz_max: 19.62                 # 2 g
      max_tilt: 0.6                 # [rad], limits |(Vx, Vy)| so u1 keeps m (Vz + g) vertical
    command_filter:                 # eta_d', eta_d'' of phi_d, theta_d: not stated in the paper
      natural_frequency: 40.0       # [rad/s] (20 diverged in closed loop)
      damping: 0.9
    use_observer: true              # compensate the FDO estimate mu1
    allocation: prioritized         # not in the paper: keep the command within the rotor limits (yaw given up
                                    #   first, then thrust) and feed back what was not delivered (anti-windup);
                                    #   "none" = the paper's: the plant clips each rotor and no law knows
    # Baselines (quad_attitude_ctrl/baselines.py; forms: implementation notes sec. 7), gains as
    # (phi, theta, psi). They ignore the observer estimate (their papers use none).
    # Values marked "tuned" come from scripts/tune_baselines.py (docs/tuning.md: method, budget, before/after);
    # tuned on the nominal paper scenario only: see the robustness check there before flying them off-nominal.
    abftsmc:                        # adaptive backstepping fast terminal SMC after [40] (Labbadi & Cherkaoui 2019)
      alpha: [37.36, 37.36, 37.36]  # tuned (docs/tuning.md); start 9.34, notes sec. 7 (public re-implementation of [40])
      beta: [0.2146, 0.2146, 0.2146]  # notes sec. 7
      exponent_p: 0.557             # p/q = 0.557, notes sec. 7 (0 < p/q < 1)
      exponent_q: 1.0
      linear_zone: 0.01             # mu: Phi(e) = e for |e| <= mu, notes sec. 7
      adaptation_rate: [69.8, 69.8, 69.8]  # tuned (docs/tuning.md); start 17.45, notes sec. 7 (gamma_eta)
      initial_gain: [5.0, 5.0, 5.0]  # tuned (docs/tuning.md); start 2.5 (khat(0) not stated; above the disturbance bound 2)
      gain_limit: [50.0, 50.0, 50.0]  # bound on khat (it only grows): ours
    bsmc:                           # backstepping SMC after [45] (not identified; notes' standard form)
      c1: [20.0, 20.0, 20.0]        # tuned (docs/tuning.md); start 10, notes sec. 7
      k: [20.0, 20.0, 20.0]         # tuned (docs/tuning.md); start 10, notes sec. 7
      eta_s: [1.768, 1.768, 1.768]  # tuned (docs/tuning.md); start 2.5, notes sec. 7 (k s carries the rest of |D| = 2)
      boundary_layer: 0.02          # phi of sat(s/phi) [rad/s]: notes sec. 7 range 0.02-0.05
    pid:                            # angle P -> rate PID, PX4 multicopter attitude/rate control style
      angle_gain: [52.0, 52.0, 22.4]  # tuned (docs/tuning.md); start PX4 MC_ROLL_P, MC_PITCH_P, MC_YAW_P (6.5, 6.5, 2.8)
      rate_gain: [240.0, 240.0, 240.0]  # tuned (docs/tuning.md); start 30 (ours: PX4's rate gains are in normalised torque)
      rate_integral_gain: [40.0, 40.0, 40.0]  # tuned (docs/tuning.md); start 40 (ours: PX4's rate I/P ratio x 30)
      rate_derivative_gain: [0.0, 0.0, 0.0]  # ours: the model has no rotor dynamics for D to damp
      integral_limit: [10.0, 10.0, 10.0]  # I clamp [rad/s^2]: ours, above the disturbance bound 2
