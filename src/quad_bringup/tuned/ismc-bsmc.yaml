# quad tune ismc-bsmc: the best of 50 trials x 40 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 33, mean J 2.892 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    ismc: {k1: 27.41, k3: 12.29, k4: 2.054}
    controller: ismc
position_controller:
  ros__parameters:
    ismc:
      k1: [15.18, 15.18]
      k3: [5.966, 5.966]
      k4: [0.5391, 0.5391]
    controller: ismc
attitude_controller:
  ros__parameters:
    bsmc:
      c1: [15.69, 15.69, 15.69]
      k: [10.55, 10.55, 10.55]
      eta_s: [2.895, 2.895, 2.895]
    controller: bsmc
    use_observer: false
    command_filter: {authority_share: 0.0}
