"""The finite-time disturbance observer node (eq 39): every tick, the rates stamped t_k and the
command held over [t_{k-1}, t_k] give the estimate of (D_phi, D_theta, D_psi) stamped t_k."""

from __future__ import annotations

from quad_common import messages
from quad_common.frames import odometry_from_values, odometry_to_state, wrench_from_values, wrench_to_inputs
from quad_common.mathops import SCALAR
from quad_common.model import commanded_rotor_relative_speed
from quad_common.node_support import QuadNode, any_unavailable, main_for
from quad_common.shared_params import model_from_params
from quad_common.topics import BODY_FRAME, DISTURBANCE_ESTIMATE, ODOM, WRENCH
from quad_observer.params import FDO_SCHEMA, observer_from_params


class ObserverNode(QuadNode):
    def __init__(self):
        super().__init__("disturbance_observer", FDO_SCHEMA)
        self.observer = observer_from_params(self.params)
        self.model = model_from_params(self.params)
        self.pub = self.publisher(DISTURBANCE_ESTIMATE)
        self._msg = None  # refilled every tick (quad_common.messages, ``out``)
        # Tick 0 has no previous command; later ticks need the wrench stamped k - 1.
        self.gate = self.tick_gate(lambda k: ("odom", "wrench") if k > 0 else ("odom",), self.on_tick,
                                   trigger="odom")
        self.gate_input("odom", ODOM)
        self.gate_input("wrench", WRENCH, tick_offset=1)
        self.estimate = (0.0, 0.0, 0.0)  # the safe output: no estimate is zero compensation

    def on_tick(self, k: int, inputs: dict) -> None:
        if self.status is not None:
            return
        if any_unavailable(inputs):  # an input rejected before any good one: hold the last estimate
            self.publish_estimate(k)
            return
        state = odometry_to_state(odometry_from_values(inputs["odom"].values))
        wrench = inputs.get("wrench")
        if wrench is None:
            held, omega_r = (0.0, 0.0, 0.0), 0.0
        else:
            command = wrench_to_inputs(self.model.arm_length, wrench_from_values(wrench.values))
            held = command[1:]
            omega_r = commanded_rotor_relative_speed(self.model, *command, SCALAR)
        estimate = self.law_output(k, lambda: self.observer.update(state.phi_dot, state.theta_dot, state.psi_dot,
                                                                    held, omega_r, self.timing.dt), "fdo")
        if estimate is not None:  # else the last estimate is held (the failure is reported)
            self.estimate = estimate
        self.publish_estimate(k)

    def publish_estimate(self, k: int) -> None:
        self._msg = messages.vector3_msg(self.timing.tick_time_ns(k), BODY_FRAME, *self.estimate, out=self._msg)
        self.publish(self.pub, self._msg)
        self.progress(k)


main = main_for(ObserverNode)

if __name__ == "__main__":
    main()
