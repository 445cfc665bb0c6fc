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
