"""The scene node: at most ``rate_hz`` frames per second of simulation time of /quad/scene (MarkerArray) and
/quad/transform (world -> base_link), drawn from data already flowing at the outer rate.

Each outer tick k it collects /quad/odom_outer, /quad/cmd/accel_z and /quad/cmd/accel_xy stamped k (a
TickGate: inputs are decoded and checked like every node's, a rejected one stands in with the last good
one). When a frame is due (quad_viz.scene.SimRatePacer) it draws the vehicle at its measured pose, the
commanded thrust m (Vx, Vy, Vz + g), and the reference: the point, the path behind and the path ahead,
all from the reference node's own trajectory with the reference node's values (the bring-up copies the
reference's section into this node's; quad_bringup.graph_config, ``borrows``). That is the function the
reference node evaluates for /quad/reference, so the point is the message's point 0, bit for bit
(tests/test_live.py), without the cost of receiving and decoding that message (the largest of its inputs:
38 us a decode). Nothing waits for this node: only the recorder subscribes to its topics.
"""

from __future__ import annotations

from quad_common.frames import odometry_from_values
from quad_common.node_runner import main_for
from quad_common.node_support import QuadNode
from quad_common.shared_params import model_from_params
from quad_common.tick_gate import TickGate, any_unavailable
from quad_common.topics import ACCEL_XY, ACCEL_Z, ODOM_OUTER, SCENE, SCENE_TRANSFORM
from quad_reference.params import REFERENCE_SCHEMA, reference_from_params
from quad_viz import markers
from quad_viz.params import SCENE_SCHEMA, scene_config_from_params
from quad_viz.scene import PathAhead, SceneBuilder, SimRatePacer, commanded_thrust

INPUTS = ("odom", "accel_z", "accel_xy")


class SceneNode(QuadNode):
    def __init__(self):
        super().__init__("scene", SCENE_SCHEMA + REFERENCE_SCHEMA)
        self.model = model_from_params(self.params)
        self.builder = SceneBuilder(scene_config_from_params(self.params, self.model))
        trajectory = reference_from_params(self.params)

        def position_at(t: float):
            sample = trajectory.evaluate(t)
            return (sample.x, sample.y, sample.z)

        self.reference_at = position_at
        # The path ahead on whole ticks, at the tick times the reference node evaluates (Timing.tick_time).
        step_ticks = max(1, round(self.params["ahead_step_s"] * self.timing.inner_rate_hz))
        self.ahead = PathAhead(position_at, self.params["ahead_s"], step_ticks * self.timing.dt,
                               time_of=lambda j: self.timing.tick_time(j * step_ticks))
        self.pacer = SimRatePacer(self.params["rate_hz"])
        self.markers_pub = self.publisher(SCENE)
        self.transform_pub = self.publisher(SCENE_TRANSFORM)
        self._transform_msg = None  # refilled every frame
        self.gate = TickGate(lambda k: INPUTS, self.on_tick, realtime=not self.lockstep, trigger="odom",
                             step=self.timing.outer_every)
        self.gate_input("odom", ODOM_OUTER)
        self.gate_input("accel_z", ACCEL_Z)
        self.gate_input("accel_xy", ACCEL_XY)

    def on_tick(self, k: int, inputs: dict) -> None:
        if self.status is not None:
            return
        self.progress(k)
        # Real time: the first ticks may come before every input has arrived once.
        if any(name not in inputs for name in INPUTS) or any_unavailable(inputs):
            return
        stamp_ns = self.timing.tick_time_ns(k)
        if not self.pacer.due(stamp_ns):
            return
        odom = odometry_from_values(inputs["odom"].values)
        vz = inputs["accel_z"].values[2]
        vx, vy = inputs["accel_xy"].values[:2]
        t = self.timing.tick_time(k)
        frame = self.builder.frame(stamp_ns, odom.position, odom.orientation, self.reference_at(t),
                                   commanded_thrust(self.model.mass, self.model.gravity, vx, vy, vz),
                                   self.ahead.points(t))
        self._transform_msg = markers.transform_stamped(frame, out=self._transform_msg)
        self.publish(self.transform_pub, self._transform_msg)
        self.publish(self.markers_pub, markers.marker_array_cdr(frame))  # bytes: see quad_viz.markers


main = main_for(SceneNode)

if __name__ == "__main__":
    main()
