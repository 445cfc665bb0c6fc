# quad tune proposed: the best of 20 trials x 8 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 18, mean J 6.006 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    adiftsmc:
      lambda_z: 19.38
      beta_z: 0.1038
      adaptation_rates: [2.46, 0.1554, 0.1554]
    controller: adiftsmc
position_controller:
  ros__parameters:
    rbfnnbc:
      virtual_gain: [4.236, 4.236]
      error_gain: [15.52, 15.52]
      learning_rate: [0.03068, 0.03068]
    controller: rbfnnbc
attitude_controller:
  ros__parameters:
    nftsmc:
      rho: [16.35, 16.35, 7.525]
      lam: [0.4834, 0.4834, 0.4834]
      reaching_gain: [2.784, 2.784, 2.784]
      terminal_gain: [81.83, 81.83, 81.83]
    controller: nftsmc
    use_observer: true
disturbance_observer:
  ros__parameters:
    fdo: {lipschitz: 56.1}
