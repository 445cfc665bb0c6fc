# The paper's scenario (config/ defaults: Section IV, D_i = 2 sin(0.8 t), 15 s) flown by RotorPy's Multirotor
# instead of the paper's eqs 1-8: the same vehicle parameters, RotorPy's rigid body in quaternion and body
# rates, rotor drag and a 5 ms motor lag (docs/plant-models.md).
plant:
  ros__parameters:
    duration_s: 15.0
    dynamics: rotorpy
