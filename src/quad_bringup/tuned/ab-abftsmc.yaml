# quad tune ab-abftsmc: the best of 50 trials x 40 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 48, mean J 4.346 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    ab: {c1: 39.06, c2_initial: 8.138, adaptation_rate: 0.01081}
    controller: ab
position_controller:
  ros__parameters:
    ab:
      c1: [18.97, 18.97]
      c2_initial: [4.726, 4.726]
      adaptation_rate: [0.5297, 0.5297]
    controller: ab
attitude_controller:
  ros__parameters:
    abftsmc:
      alpha: [21.62, 21.62, 21.62]
      initial_gain: [8.004, 8.004, 8.004]
      adaptation_rate: [24.47, 24.47, 24.47]
    controller: abftsmc
    use_observer: false
    command_filter: {authority_share: 0.0}
