# quad tune pid: the best of 20 trials x 8 members of train.yaml (seed 1101), sampler tpe, seed 0; trial 18, mean J 12.07 (docs/tuning.md).
# The scheme's law selection and its tuned gains; every other value as configured.
# Fly it: quad run --params THIS_FILE (or --scenario THIS_FILE).
altitude_controller:
  ros__parameters:
    pid: {position_gain: 1.76, velocity_gain: 9.265, velocity_integral_gain: 4.185}
    controller: pid
position_controller:
  ros__parameters:
    pid:
      position_gain: [3.988, 3.988]
      velocity_gain: [14.23, 14.23]
      velocity_integral_gain: [0.09187, 0.09187]
    controller: pid
attitude_controller:
  ros__parameters:
    pid:
      angle_gain: [21.42, 21.42, 7.538]
      rate_gain: [76.54, 76.54, 76.54]
      rate_integral_gain: [1.328, 1.328, 1.328]
    controller: pid
    use_observer: false
