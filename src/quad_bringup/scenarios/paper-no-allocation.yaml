# The paper's scenario (paper.yaml) with the control allocation off: the laws' commands go to the plant
# as they are and the plant clips each rotor on its own (the paper's setting, and this project's before
# the allocation existed: docs/paper-notes.md, section 12).
plant:
  ros__parameters:
    duration_s: 15.0
attitude_controller:
  ros__parameters:
    allocation: none
