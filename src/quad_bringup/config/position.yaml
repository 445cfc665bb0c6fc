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
