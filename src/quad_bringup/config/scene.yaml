# The 3D scene node (quad_viz.scene_node): frames of /quad/scene (MarkerArray) and /quad/transform
# (world -> base_link) for Foxglove, drawn from the outer-tick topics. It also reads the reference node's
# trajectory values (the bring-up copies them into its section) to draw the reference path ahead.
scene:
  ros__parameters:
    rate_hz: 30.0          # frames per second of simulation time
    trail_s: 10.0          # the vehicle's trail [s]
    behind_s: 5.0          # reference path behind the reference point [s]
    ahead_s: 3.0           # reference path ahead of it [s]
    ahead_step_s: 0.1      # its sample spacing [s]
    history_step_s: 0.1    # spacing of the points kept for the trail and the path behind [s]
    thrust_arrow_m: 0.3    # commanded-thrust arrow length at hover thrust m g [m]
