# quad tune pid: the best of 100 trials x 40 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 55, mean J 2.795 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    pid: {position_gain: 5.377, velocity_gain: 70.86, velocity_integral_gain: 25.75}
    controller: pid
position_controller:
  ros__parameters:
    pid:
      position_gain: [7.525, 7.525]
      velocity_gain: [20.67, 20.67]
      velocity_integral_gain: [0.06971, 0.06971]
    controller: pid
attitude_controller:
  ros__parameters:
    pid:
      angle_gain: [2.119, 2.119, 35.64]
      rate_gain: [195.7, 195.7, 195.7]
      rate_integral_gain: [2.127, 2.127, 2.127]
    controller: pid
    use_observer: false
    command_filter: {authority_share: 0.0}
