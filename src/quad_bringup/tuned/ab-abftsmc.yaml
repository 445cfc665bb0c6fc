# quad tune ab-abftsmc: the best of 100 trials x 40 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 54, mean J 4.258 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    ab: {c1: 83.32, c2_initial: 6.195, adaptation_rate: 0.006973}
    controller: ab
position_controller:
  ros__parameters:
    ab:
      c1: [18.15, 18.15]
      c2_initial: [3.854, 3.854]
      adaptation_rate: [1.153, 1.153]
    controller: ab
attitude_controller:
  ros__parameters:
    abftsmc:
      alpha: [23.35, 23.35, 23.35]
      initial_gain: [8.086, 8.086, 8.086]
      adaptation_rate: [20.5, 20.5, 20.5]
    controller: abftsmc
    use_observer: false
    command_filter: {authority_share: 0.0}
