# quad tune pid: the best of 50 trials x 40 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 34, mean J 3.068 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    pid: {position_gain: 12.15, velocity_gain: 11.51, velocity_integral_gain: 20.29}
    controller: pid
position_controller:
  ros__parameters:
    pid:
      position_gain: [5.725, 5.725]
      velocity_gain: [24.94, 24.94]
      velocity_integral_gain: [0.09623, 0.09623]
    controller: pid
attitude_controller:
  ros__parameters:
    pid:
      angle_gain: [3.127, 3.127, 32.61]
      rate_gain: [88.07, 88.07, 88.07]
      rate_integral_gain: [13.51, 13.51, 13.51]
    controller: pid
    use_observer: false
    command_filter: {authority_share: 0.0}
