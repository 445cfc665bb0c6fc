# quad tune proposed: the best of 100 trials x 40 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 92, mean J 3.148 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    adiftsmc:
      lambda_z: 72.86
      beta_z: 0.3728
      adaptation_rates: [0.01539, 0.005444, 0.005444]
    controller: adiftsmc
position_controller:
  ros__parameters:
    rbfnnbc:
      virtual_gain: [10.03, 10.03]
      error_gain: [15.55, 15.55]
      learning_rate: [0.01049, 0.01049]
    controller: rbfnnbc
attitude_controller:
  ros__parameters:
    nftsmc:
      rho: [6.457, 6.457, 5.083]
      lam: [0.587, 0.587, 0.587]
      reaching_gain: [14.56, 14.56, 14.56]
      terminal_gain: [14.66, 14.66, 14.66]
    controller: nftsmc
    use_observer: true
disturbance_observer:
  ros__parameters:
    fdo: {lipschitz: 24.83}
