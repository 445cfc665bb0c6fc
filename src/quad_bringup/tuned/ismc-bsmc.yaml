# quad tune ismc-bsmc: the best of 20 trials x 8 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 6, mean J 4.561 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    ismc: {k1: 17.14, k3: 3.142, k4: 0.8386}
    controller: ismc
position_controller:
  ros__parameters:
    ismc:
      k1: [16.7, 16.7]
      k3: [4.884, 4.884]
      k4: [0.4314, 0.4314]
    controller: ismc
attitude_controller:
  ros__parameters:
    bsmc:
      c1: [45.0, 45.0, 45.0]
      k: [26.21, 26.21, 26.21]
      eta_s: [1.419, 1.419, 1.419]
    controller: bsmc
    use_observer: false
