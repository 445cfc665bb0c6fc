# quad tune proposed: the best of 250 trials x 8 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 175, mean J 2.352 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    adiftsmc:
      lambda_z: 64.48
      beta_z: 2.124
      adaptation_rates: [0.01064, 0.01097, 0.01097]
    controller: adiftsmc
position_controller:
  ros__parameters:
    rbfnnbc:
      virtual_gain: [9.959, 9.959]
      error_gain: [19.43, 19.43]
      learning_rate: [0.07666, 0.07666]
    controller: rbfnnbc
attitude_controller:
  ros__parameters:
    nftsmc:
      rho: [5.033, 5.033, 12.07]
      lam: [8.698, 8.698, 8.698]
      reaching_gain: [1.019, 1.019, 1.019]
      terminal_gain: [71.14, 71.14, 71.14]
    controller: nftsmc
    use_observer: true
disturbance_observer:
  ros__parameters:
    fdo: {lipschitz: 35.32}
