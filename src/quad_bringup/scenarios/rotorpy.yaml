# The paper's scenario (config/ defaults: Section IV, D_i = 2 sin(0.8 t), 15 s) flown by RotorPy's Multirotor
# instead of the paper's eqs 1-8: the same vehicle parameters, RotorPy's rigid body in quaternion and body
# rates, rotor drag and a 5 ms motor lag (docs/plant-models.md). The lagging rotors' applied torques reach
# the observer from the rotor telemetry, as plant.rotor.time_constant_s > 0 needs.
plant:
  ros__parameters:
    duration_s: 15.0
    dynamics: rotorpy
    rotor:
      time_constant_s: 0.005      # RotorPy's own motor time constant for its Hummingbird (the paper has no lag)
disturbance_observer:
  ros__parameters:
    torque_source: telemetry
