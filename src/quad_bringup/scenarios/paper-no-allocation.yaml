# The paper's scenario (paper.yaml) with the paper's own inner loop: the control allocation off (the laws'
# commands go to the plant as they are and the plant clips each rotor on its own: docs/paper-notes.md,
# section 12), the tilt of eqs (10)-(11) taken against Vz + g as printed (T15), RBFNNBC on the measured
# position (P8), ADIFTSMC's Vz unscaled (no hover-thrust estimate, A8) and the desired-angle filters unbounded
# (T17). This is this project's setting before the allocation existed, and it reproduces the
# figures measured then to the last bit.
plant:
  ros__parameters:
    duration_s: 15.0
attitude_controller:
  ros__parameters:
    allocation: none
    mapping:
      tilt_reference: vertical
    command_filter:
      authority_share: 0.0
position_controller:
  ros__parameters:
    rbfnnbc:
      position_filter: 0.0
altitude_controller:
  ros__parameters:
    adiftsmc:
      hover_thrust_time_constant: 0.0
