# quad tune ab-abftsmc: the best of 20 trials x 8 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 9, mean J 4.494 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    ab: {c1: 4.659, c2_initial: 40.33, adaptation_rate: 0.05233}
    controller: ab
position_controller:
  ros__parameters:
    ab:
      c1: [14.04, 14.04]
      c2_initial: [7.468, 7.468]
      adaptation_rate: [0.006866, 0.006866]
    controller: ab
attitude_controller:
  ros__parameters:
    abftsmc:
      alpha: [104.6, 104.6, 104.6]
      initial_gain: [0.599, 0.599, 0.599]
      adaptation_rate: [1.227, 1.227, 1.227]
    controller: abftsmc
    use_observer: false
