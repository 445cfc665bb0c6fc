# A waypoint tour: a 1 m square at 0.5 m above the start, climbing on the first leg and landing back at
# the start on the last, with two yaw turns; the vehicle passes each point at its time on a minimum-snap
# path (at rest at the first and last point), under the paper's disturbance D_i = 2 sin(0.8 t).
plant:
  ros__parameters:
    duration_s: 15.0
reference:
  ros__parameters:
    trajectory:
      type: waypoints
    waypoints:
      time_s: [0.0, 3.0, 6.0, 9.0, 12.0, 15.0]
      x: [0.0, 1.0, 1.0, 0.0, 0.0, 0.0]
      y: [0.0, 0.0, 1.0, 1.0, 0.0, 0.0]
      z: [0.0, 0.5, 0.5, 0.5, 0.5, 0.0]
      psi: [0.0, 0.0, 0.5, 0.5, 0.0, 0.0]
      method: minimum_snap
