# quad tune ismc-bsmc: the best of 100 trials x 40 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 65, mean J 2.731 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    ismc: {k1: 23.85, k3: 7.128, k4: 2.574}
    controller: ismc
position_controller:
  ros__parameters:
    ismc:
      k1: [10.77, 10.77]
      k3: [12.46, 12.46]
      k4: [0.4665, 0.4665]
    controller: ismc
attitude_controller:
  ros__parameters:
    bsmc:
      c1: [11.43, 11.43, 11.43]
      k: [8.688, 8.688, 8.688]
      eta_s: [6.472, 6.472, 6.472]
    controller: bsmc
    use_observer: false
    command_filter: {authority_share: 0.0}
