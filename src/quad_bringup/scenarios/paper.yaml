# The paper's Section IV scenario. The shipped config/ files hold it as their defaults (initial states
# 0.001, D_i = 2 sin(0.8 t) on all six axes, the x_d/y_d steps, z_d = sin t, psi_d = sin 0.8t, 15 s);
# this file only pins the duration so that the scenario is named explicitly.
plant:
  ros__parameters:
    duration_s: 15.0
