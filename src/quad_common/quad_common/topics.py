"""The graph's topics: names, standard message types, QoS and rates, in one place.

docs/architecture.md renders this table; nodes, the recorder, replay and tests all read it from here.
Frames follow REP-103/105: ``world`` is ENU, ``base_link`` is FLU; SI units throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

WORLD_FRAME = "world"
BODY_FRAME = "base_link"


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as plain data (convert with :func:`to_rclpy_qos`)."""

    reliability: str = "reliable"  # or "best_effort"
    durability: str = "volatile"  # or "transient_local"
    history: str = "keep_last"  # or "keep_all"
    # A reliable keep-last writer drops a sample its slowest reader has not yet acknowledged once
    # `depth` newer ones exist. The plant is paced by the controllers, not by the recorder, so a
    # recorder starved of CPU (two graphs on two cores) can fall behind: 1000 samples is 2 s at 500 Hz
    # (with 100, such a run lost 6 of 201 samples).
    depth: int = 1000


@dataclass(frozen=True)
class Topic:
    name: str
    type_name: str  # ROS 2 interface name, e.g. "nav_msgs/msg/Odometry"
    publisher: str  # node name
    subscribers: tuple[str, ...]
    rate: str  # "tick" (inner rate), "outer" (outer rate), "scene" (scene.rate_hz of simulation time) or "event"
    content: str
    qos: QosSpec = QosSpec()
    # Nodes that subscribe only in some configurations. Such a node names the topic in its ``ready``
    # report (key ``subscribes``), and the publisher then waits for it too (only the plant reads those
    # reports, so only the plant's topics can have optional subscribers).
    optional_subscribers: tuple[str, ...] = ()


# Lockstep needs every message: reliable, and a history deep enough that a slow subscriber never loses
# one while the sender runs ahead (see QosSpec.depth).
LOCKSTEP_QOS = QosSpec()

CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", "plant", ("*",), "outer",
              "simulation time, at the outer ticks and the last tick; every node runs on use_sim_time")
ODOM = Topic("/quad/odom", "nav_msgs/msg/Odometry", "plant",
             ("disturbance_observer", "attitude_controller", "recorder"), "tick",
             "pose in world (ENU), twist in base_link (FLU): body velocity and body rates")
GROUND_TRUTH = Topic("/quad/ground_truth", "nav_msgs/msg/Odometry", "plant", ("recorder",), "tick",
                     "the true state, laid out as /quad/odom; published only when plant.noise.* configures sensor "
                     "noise or bias (then /quad/odom and /quad/imu carry the measurement)")
ODOM_OUTER = Topic("/quad/odom_outer", "nav_msgs/msg/Odometry", "plant",
                   ("reference", "altitude_controller", "position_controller", "scene", "recorder"), "outer",
                   "the same odometry, decimated to the outer-loop ticks so outer nodes sleep in between")
IMU = Topic("/quad/imu", "sensor_msgs/msg/Imu", "plant", ("recorder",), "tick",
            "orientation, body rates and specific force (body frame)")
ROTOR_SPEEDS = Topic("/quad/rotor_speeds", "sensor_msgs/msg/JointState", "plant", ("recorder",), "tick",
                     "joints rotor_1..rotor_4: velocity = rotor speed w_i [rad/s] at the stamp t_k (without "
                     "motor lag: the speeds held over [t_k-1, t_k]); position and effort empty",
                     optional_subscribers=("disturbance_observer",))
REFERENCE = Topic("/quad/reference", "trajectory_msgs/msg/MultiDOFJointTrajectory", "reference",
                  ("altitude_controller", "position_controller", "attitude_controller", "recorder"), "outer",
                  "x_d, y_d, z_d, psi_d with first and second derivatives, one point per inner tick "
                  "of the coming outer period")
ACCEL_Z = Topic("/quad/cmd/accel_z", "geometry_msgs/msg/AccelStamped", "altitude_controller",
                ("attitude_controller", "scene", "recorder"), "outer", "Vz (linear.z) [m/s^2]")
ACCEL_XY = Topic("/quad/cmd/accel_xy", "geometry_msgs/msg/AccelStamped", "position_controller",
                 ("attitude_controller", "scene", "recorder"), "outer", "Vx, Vy (linear.x, linear.y) [m/s^2]")
DISTURBANCE_ESTIMATE = Topic("/quad/disturbance_estimate", "geometry_msgs/msg/Vector3Stamped",
                             "disturbance_observer", ("attitude_controller", "recorder"), "tick",
                             "estimate mu1 of (D_phi, D_theta, D_psi) [rad/s^2]")
UNALLOCATED_ACCEL = Topic("/quad/cmd/accel_unallocated", "geometry_msgs/msg/AccelStamped", "attitude_controller",
                          ("altitude_controller", "position_controller", "recorder"), "outer",
                          "(Vx, Vy, Vz) commanded minus realized (Vz clip, tilt limit, thrust the allocation "
                          "changed), mean over the outer period ending at the stamp, on the tick before each outer "
                          "tick; zero with allocation none [m/s^2]")
ATTITUDE_SETPOINT = Topic("/quad/attitude_setpoint", "geometry_msgs/msg/Vector3Stamped",
                          "attitude_controller", ("recorder",), "tick",
                          "filtered desired angles (phi_d, theta_d, psi_d) [rad]")
WRENCH = Topic("/quad/cmd/wrench", "geometry_msgs/msg/WrenchStamped", "attitude_controller",
               ("plant", "disturbance_observer", "recorder"), "tick",
               "force.z = u1 [N]; torque = (l u2, l u3, u4) [N m] in base_link")
DISTURBANCE = Topic("/quad/disturbance", "geometry_msgs/msg/WrenchStamped", "plant", ("recorder",), "tick",
                    "true disturbance: force = (Dx, Dy, Dz) [m/s^2], torque = (Dphi, Dtheta, Dpsi) [rad/s^2]")
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "*", ("plant", "recorder"), "event",
                    "per node: ready (the plant starts once all are), faults, exit status")

# The 3D scene (quad_viz): drawn from the outer-tick topics above at scene.rate_hz of simulation time, so that
# a bag shows the same picture in Foxglove as a live run. tf2_msgs/TFMessage on /tf is not on PyPI, so the
# frames go out as a TransformStamped, which Foxglove's 3D panel takes as a transform too.
SCENE = Topic("/quad/scene", "visualization_msgs/msg/MarkerArray", "scene", ("recorder",), "scene",
              "vehicle (body, rotor arms, rotors in base_link), trail, reference path behind and ahead, reference "
              "point, commanded thrust m (Vx, Vy, Vz + g) as an arrow (world)")
SCENE_TRANSFORM = Topic("/quad/transform", "geometry_msgs/msg/TransformStamped", "scene", ("recorder",), "scene",
                        "world -> base_link: the vehicle's pose at the scene's stamp")

ALL_TOPICS: tuple[Topic, ...] = (CLOCK, ODOM, ODOM_OUTER, GROUND_TRUTH, IMU, ROTOR_SPEEDS, REFERENCE, ACCEL_Z,
                                 ACCEL_XY, DISTURBANCE_ESTIMATE, ATTITUDE_SETPOINT, WRENCH, UNALLOCATED_ACCEL,
                                 DISTURBANCE, DIAGNOSTICS, SCENE, SCENE_TRANSFORM)
BY_NAME = {t.name: t for t in ALL_TOPICS}


def to_rclpy_qos(spec: QosSpec):
    """The rclpy QoSProfile for a spec (imports rclpy lazily: laws and tools stay ROS-free)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE if spec.reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE),
        history=HistoryPolicy.KEEP_ALL if spec.history == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
    )


def markdown_table() -> str:
    """The topic table for docs/architecture.md (optional subscribers in parentheses)."""
    rows = ["| topic | type | from -> to | rate | QoS | content |", "|---|---|---|---|---|---|"]
    for t in ALL_TOPICS:
        q = t.qos
        qos = f"{q.reliability}, {q.durability}, {q.history}({q.depth})"
        to = ", ".join(t.subscribers + tuple(f"({n})" for n in t.optional_subscribers))
        rows.append(f"| `{t.name}` | {t.type_name} | {t.publisher} -> {to} | {t.rate} | {qos} | {t.content} |")
    return "\n".join(rows)
