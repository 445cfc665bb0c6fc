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
