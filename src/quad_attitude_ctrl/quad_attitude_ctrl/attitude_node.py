"""The attitude controller node: every tick, eqs (9)-(11), the command filter, the NFTSMC law and the
control allocation (the InnerLoop) turn the held Vx, Vy, Vz, psi_d at this tick and the observer's
estimate into the wrench command stamped t_k: with ``allocation: prioritized`` the wrench the rotors can
deliver. On the tick before each outer tick it also publishes the outer period's unallocated (Vx, Vy,
Vz) for the outer loops' anti-windup. A command the allocator had to replace (non-finite) or raise
(negative thrust) is counted (``infeasible_commands`` in the exit summary) and reported on /diagnostics
(``infeasible_command``, level warn), never published as it was."""

from __future__ import annotations

import math

from quad_attitude_ctrl.params import ATTITUDE_LAWS, attitude_schema, inner_loop_from_params
from quad_common import messages
from quad_common.frames import (
    Wrench,
    inputs_to_wrench,
    odometry_from_values,
    odometry_to_state,
    reference_from_values,
)
from quad_common.input_checks import REPORT_EVERY, REPORT_FIRST
from quad_common.node_runner import main_for
from quad_common.node_support import QuadNode
from quad_common.tick_gate import any_unavailable
from quad_common.topics import (
    ACCEL_XY,
    ACCEL_Z,
    ATTITUDE_SETPOINT,
    DISTURBANCE_ESTIMATE,
    ODOM,
    REFERENCE,
    UNALLOCATED_ACCEL,
    WORLD_FRAME,
    WRENCH,
)
from quad_common.validation import ACCEL_FIELDS, ESTIMATE_FIELDS, WRENCH_FIELDS

INNER_INPUTS = ("odom", "estimate")
OUTER_INPUTS = INNER_INPUTS + ("accel_z", "accel_xy", "reference")


class AttitudeNode(QuadNode):
    def __init__(self):
        super().__init__("attitude_controller", attitude_schema(), ATTITUDE_LAWS, mutable_extra=("use_observer",))
        self.enable_switching(self.timing.dt)
        self.loop = inner_loop_from_params(self.params, self.switcher.active)
        self.arm_length = self.loop.model.arm_length
        self.pub_wrench = self.publisher(WRENCH)
        self.pub_setpoint = self.publisher(ATTITUDE_SETPOINT)
        self.pub_unallocated = self.publisher(UNALLOCATED_ACCEL)
        # Serialized once, restamped and refilled in their bytes every tick (quad_common.cdr.Encoder).
        self._wrench_raw = messages.encoder(messages.wrench_msg(0, Wrench(0.0, 0.0, 0.0, 0.0)), WRENCH_FIELDS)
        self._setpoint_raw = messages.encoder(messages.vector3_msg(0, WORLD_FRAME, 0.0, 0.0, 0.0), ESTIMATE_FIELDS)
        self._unallocated_raw = messages.encoder(messages.accel_msg(0, 0.0, 0.0, 0.0), ACCEL_FIELDS)
        self.acceleration = (0.0, 0.0, 0.0)
        self.reference = None  # the latest reference message and the tick of its first point
        self.reference_tick = 0
        self.gate = self.tick_gate(lambda k: OUTER_INPUTS if self.timing.is_outer_tick(k) else INNER_INPUTS,
                                   self.on_tick, trigger="odom")
        for name, topic in (("odom", ODOM), ("estimate", DISTURBANCE_ESTIMATE), ("accel_z", ACCEL_Z),
                            ("accel_xy", ACCEL_XY), ("reference", REFERENCE)):
            self.gate_input(name, topic)
        # The safe output, until a first command exists: level hover thrust m g with zero torques.
        model = self.loop.model
        self.command = (model.mass * model.gravity, 0.0, 0.0, 0.0)

    def registry_schema(self):
        return attitude_schema()

    def on_tick(self, k: int, inputs: dict) -> None:
        if self.status is not None:
            return
        if any_unavailable(inputs):  # an input rejected before any good one: hold the last command
            self.publish_command(k)
            return
        # The trial of a law switched to runs on the last tick's inputs; the inner loop aligns it to this one's.
        if self.apply_switch(k, self.loop.last_output, self.loop.law_inputs, align=False) is not None:
            self.loop.switch_law(self.switcher.active)  # aligned inside, once the setpoint is known
            self.loop.use_observer = self.switcher.values["use_observer"]
        if "accel_z" in inputs and "accel_xy" in inputs:
            vxy, vz = inputs["accel_xy"].values, inputs["accel_z"].values  # accel.linear (x, y, z)
            self.acceleration = (vxy[0], vxy[1], vz[2])
        if "reference" in inputs:
            self.reference = inputs["reference"]
            self.reference_tick = self.tick_of(self.reference)
        if self.reference is None:
            return  # real-time mode before the first reference: nothing to track yet
        points = self.reference.values
        ref = reference_from_values(points[min(max(k - self.reference_tick, 0), len(points) - 1)])
        state = odometry_to_state(odometry_from_values(inputs["odom"].values))
        est = inputs.get("estimate")
        estimate = est.values if est is not None else (0.0, 0.0, 0.0)
        infeasible = self.loop.infeasible_commands

        def step():
            command = self.loop.update((state.phi, state.theta, state.psi),
                                       (state.phi_dot, state.theta_dot, state.psi_dot), self.acceleration,
                                       (ref.psi, ref.psi_dot, ref.psi_ddot), estimate)
            # The allocation turns a non-finite law output into a finite command; the law has failed all the
            # same, and law_output must see it (a stream of failures is law_lost: the plant's failsafe).
            law = self.loop.last_output
            return command if all(math.isfinite(u) for u in law) else (command[0], *law)

        command = self.law_output(k, step, self.switcher.active_name)
        if command is not None:  # else the last command is held (the failure is reported)
            self.command = command
        if self.loop.infeasible_commands != infeasible:
            n = self.loop.infeasible_commands
            if n <= REPORT_FIRST or n % REPORT_EVERY == 0:
                self.report("warn", "infeasible_command", tick=k, count=n,
                            delivered=", ".join(f"{u:.6g}" for u in self.command))
        self.publish_command(k)

    def publish_command(self, k: int) -> None:
        ns = self.timing.tick_time_ns(k)
        wrench = inputs_to_wrench(self.arm_length, *self.command)
        self.publish(self.pub_wrench, self._wrench_raw.encode(ns, (0.0, 0.0, *wrench)))
        angles = self.loop.setpoint.angles if self.loop.setpoint is not None else (0.0, 0.0, 0.0)
        self.publish(self.pub_setpoint, self._setpoint_raw.encode(ns, angles))
        if self.timing.is_outer_tick(k + 1):  # the outer loops' next tick waits for it
            self.publish(self.pub_unallocated, self._unallocated_raw.encode(ns, self.loop.outer_feedback()))
        self.progress(k)

    def summary(self) -> dict:
        return {**super().summary(), "infeasible_commands": self.loop.infeasible_commands}


main = main_for(AttitudeNode)

if __name__ == "__main__":
    main()
