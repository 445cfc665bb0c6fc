# quad tune ab-abftsmc: the best of 250 trials x 8 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 217, mean J 3.121 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    ab: {c1: 12.73, c2_initial: 46.23, adaptation_rate: 0.01294}
    controller: ab
position_controller:
  ros__parameters:
    ab:
      c1: [11.14, 11.14]
      c2_initial: [12.8, 12.8]
      adaptation_rate: [0.1126, 0.1126]
    controller: ab
attitude_controller:
  ros__parameters:
    abftsmc:
      alpha: [110.3, 110.3, 110.3]
      initial_gain: [0.8137, 0.8137, 0.8137]
      adaptation_rate: [8.334, 8.334, 8.334]
    controller: abftsmc
    use_observer: false
    command_filter: {authority_share: 0.0}
