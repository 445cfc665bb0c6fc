# quad tune proposed: the best of 50 trials x 40 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 46, mean J 3.763 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    adiftsmc:
      lambda_z: 46.14
      beta_z: 0.3824
      adaptation_rates: [0.006937, 0.01046, 0.01046]
    controller: adiftsmc
position_controller:
  ros__parameters:
    rbfnnbc:
      virtual_gain: [5.305, 5.305]
      error_gain: [25.22, 25.22]
      learning_rate: [0.01211, 0.01211]
    controller: rbfnnbc
attitude_controller:
  ros__parameters:
    nftsmc:
      rho: [4.987, 4.987, 9.893]
      lam: [0.7216, 0.7216, 0.7216]
      reaching_gain: [19.89, 19.89, 19.89]
      terminal_gain: [8.148, 8.148, 8.148]
    controller: nftsmc
    use_observer: true
disturbance_observer:
  ros__parameters:
    fdo: {lipschitz: 20.42}
