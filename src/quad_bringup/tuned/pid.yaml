# quad tune pid: the best of 250 trials x 8 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 138, mean J 2.562 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    pid: {position_gain: 14.86, velocity_gain: 79.47, velocity_integral_gain: 0.05682}
    controller: pid
position_controller:
  ros__parameters:
    pid:
      position_gain: [8.561, 8.561]
      velocity_gain: [21.11, 21.11]
      velocity_integral_gain: [0.05848, 0.05848]
    controller: pid
attitude_controller:
  ros__parameters:
    pid:
      angle_gain: [3.466, 3.466, 17.32]
      rate_gain: [391.1, 391.1, 391.1]
      rate_integral_gain: [2.26, 2.26, 2.26]
    controller: pid
    use_observer: false
    command_filter: {authority_share: 0.0}
