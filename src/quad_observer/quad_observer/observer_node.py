"""The finite-time disturbance observer node (eq 39): every tick, the rates stamped t_k and the torques
over [t_{k-1}, t_k] give the estimate of (D_phi, D_theta, D_psi) stamped t_k. The torques are the
command held over the interval (``torque_source: command``, the wrench stamped t_{k-1}) or what the
rotors applied (``telemetry``: the plant's rotor speeds stamped t_k, the interval's end, through the
nominal mixer; with motor lag the command is not what the rotors deliver)."""

from __future__ import annotations

from quad_common import messages
from quad_common.frames import odometry_from_values, odometry_to_state, wrench_from_values, wrench_to_inputs
from quad_common.law_api import observer_inputs
from quad_common.mathops import SCALAR
from quad_common.model import rotor_inputs
from quad_common.node_runner import main_for
from quad_common.node_support import QuadNode
from quad_common.shared_params import model_from_params
from quad_common.tick_gate import any_unavailable
from quad_common.topics import BODY_FRAME, DISTURBANCE_ESTIMATE, ODOM, ROTOR_SPEEDS, WRENCH
from quad_common.validation import ESTIMATE_FIELDS
from quad_observer.params import FDO_SCHEMA, observer_from_params


class ObserverNode(QuadNode):
    def __init__(self):
        super().__init__("disturbance_observer", FDO_SCHEMA)
        self.observer = observer_from_params(self.params)
        self.model = model_from_params(self.params)
        self.pub = self.publisher(DISTURBANCE_ESTIMATE)
        # Serialized once, restamped and refilled in its bytes every tick (quad_common.cdr.Encoder).
        self._raw = messages.encoder(messages.vector3_msg(0, BODY_FRAME, 0.0, 0.0, 0.0), ESTIMATE_FIELDS)
        self.telemetry = self.params["torque_source"] == "telemetry"
        if self.telemetry:  # the rotor speeds stamped k end the interval [k-1, k]
            self.gate = self.tick_gate(lambda k: ("odom", "rotors"), self.on_tick, trigger="odom")
            self.gate_input("rotors", ROTOR_SPEEDS)
            self.optional_subscriptions.append(ROTOR_SPEEDS.name)
            # The topic table has this node read the wrench: it does, unused (raw, not even decoded).
            self.subscribe(WRENCH, lambda msg: None, raw=True)
        else:  # tick 0 has no previous command; later ticks need the wrench stamped k - 1
            self.gate = self.tick_gate(lambda k: ("odom", "wrench") if k > 0 else ("odom",), self.on_tick,
                                       trigger="odom")
            self.gate_input("wrench", WRENCH, tick_offset=1)
        self.gate_input("odom", ODOM)
        self.estimate = (0.0, 0.0, 0.0)  # the safe output: no estimate is zero compensation

    def on_tick(self, k: int, inputs: dict) -> None:
        if self.status is not None:
            return
        if any_unavailable(inputs):  # an input rejected before any good one: hold the last estimate
            self.publish_estimate(k)
            return
        state = odometry_to_state(odometry_from_values(inputs["odom"].values))
        wrench, rotors = inputs.get("wrench"), inputs.get("rotors")
        applied = rotor_inputs(self.model, SCALAR, *rotors.values) if rotors is not None else None
        command = wrench_to_inputs(self.model.arm_length, wrench_from_values(wrench.values)) if wrench else None
        law_inputs = observer_inputs(state, self.model, command=command, applied=applied)
        estimate = self.law_output(k, lambda: self.observer.update(law_inputs, self.timing.dt), "fdo")
        if estimate is not None:  # else the last estimate is held (the failure is reported)
            self.estimate = estimate
        self.publish_estimate(k)

    def publish_estimate(self, k: int) -> None:
        self.publish(self.pub, self._raw.encode(self.timing.tick_time_ns(k), self.estimate))
        self.progress(k)


main = main_for(ObserverNode)

if __name__ == "__main__":
    main()
