# quad tune ismc-bsmc: the best of 250 trials x 8 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 248, mean J 2.528 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    ismc: {k1: 47.87, k3: 18.05, k4: 3.13}
    controller: ismc
position_controller:
  ros__parameters:
    ismc:
      k1: [9.963, 9.963]
      k3: [11.79, 11.79]
      k4: [0.5532, 0.5532]
    controller: ismc
attitude_controller:
  ros__parameters:
    bsmc:
      c1: [17.06, 17.06, 17.06]
      k: [5.874, 5.874, 5.874]
      eta_s: [3.865, 3.865, 3.865]
    controller: bsmc
    use_observer: false
    command_filter: {authority_share: 0.0}
