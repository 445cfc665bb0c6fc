"""The in-process simulator: the oracle for the node graph and the fast path for studies.

:class:`Cascade` composes the very law objects the nodes hold, in the order and at the rates of Fig. 2
and of the lockstep graph (docs/architecture.md, "Time"). At tick k (t_k = k / inner_rate):

1. the plant's state at t_k is measured (through the same odometry conversions the graph applies);
2. on outer ticks, the reference is evaluated at t_k and the altitude and position laws compute
   Vz and (Vx, Vy), held until the next outer tick;
3. the observer takes the rates at t_k and the command held over [t_{k-1}, t_k] (as received on the
   wrench topic) and returns its estimate;
4. the inner loop maps (Vx, Vy, Vz, psi_d(t_k)) to u1 and desired angles, filters them, runs the
   attitude law and the control allocation; the command goes through the wrench conversion;
5. the plant integrates [t_k, t_{k+1}] with the command held.

On outer ticks after the first, the altitude and position laws' ``anti_windup`` first gets the inner
loop's unallocated (Vx, Vy, Vz) of the outer period that just ended (``InnerLoop.outer_feedback``), which
the attitude node publishes on the tick before (``/quad/cmd/accel_unallocated``).

With sensor noise (``plant.noise.*``, quad_plant.sensor_noise) the controllers see the noisy odometry the
plant node publishes (the same draws: the generator is keyed by seed, tick and channel) and the signal
log holds the true state (the plant's /quad/ground_truth). With ``disturbance_observer.torque_source:
telemetry`` the observer takes the torques of the rotor speeds the plant had at t_k, as the node reads
them from /quad/rotor_speeds.

Values pass through exactly the conversions the messages apply, so a lockstep graph run reproduces this
simulation to the last bit. With ``ops=ARRAY`` the same code steps a batch (every parameter and state
an array over runs); the batch path skips the message conversions, which are scalar-only and exact
to round-off anyway.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from quad_altitude_ctrl.params import ALTITUDE_LAWS
from quad_attitude_ctrl.params import ATTITUDE_LAWS, inner_loop_from_params
from quad_bringup.graph_config import NODE_BY_NAME, RunConfig
from quad_common.frames import (
    VehicleState,
    inputs_to_wrench,
    measured,
    odometry_to_state,
    reference_roundtrip,
    state_to_odometry,
    wrench_to_inputs,
)
from quad_common.law_api import altitude_inputs, observer_inputs, position_inputs
from quad_common.laws import LawSwitcher
from quad_common.mathops import SCALAR
from quad_common.metrics import COMPLETED, SIGNALS
from quad_common.model import rotor_inputs
from quad_common.shared_params import model_from_params, timing_from_params
from quad_observer.params import observer_from_params
from quad_plant.dynamics import check_limits
from quad_plant.params import limits_from_params, noise_from_params, plant_from_params
from quad_position_ctrl.params import POSITION_LAWS
from quad_reference.params import reference_from_params

NON_FINITE_COMMAND = "non_finite_command"


class Cascade:
    """Fig. 2's loops composed in-process. ``step()`` advances one inner tick."""

    def __init__(self, config: RunConfig, ops=SCALAR, plant=None, message_roundtrip: bool | None = None,
                 noise=None, noise_member=0):
        self.config = config
        self.ops = ops
        plant_values = config.node("plant")
        self.timing = timing_from_params(plant_values)
        self.dt = self.timing.dt
        self.outer_dt = self.dt * self.timing.outer_every
        self.plant = plant if plant is not None else plant_from_params(plant_values, ops)
        self.limits = limits_from_params(plant_values)
        self.reference = reference_from_params(config.node("reference"))
        # The controllers' laws, switchable like the nodes' (same LawSwitcher, same tick boundaries).
        self.altitude = self._switcher(ALTITUDE_LAWS, "altitude_controller", self.outer_dt)
        self.position = self._switcher(POSITION_LAWS, "position_controller", self.outer_dt)
        self.attitude = self._switcher(ATTITUDE_LAWS, "attitude_controller", self.dt)
        self.observer = observer_from_params(config.node("disturbance_observer"), ops)
        self.inner = inner_loop_from_params(config.node("attitude_controller"), self.attitude.active, ops)
        self.last_outer_output = {"altitude": None, "position": None}
        self.switches: list[dict] = []
        self.controller_model = model_from_params(config.node("attitude_controller"))
        self.arm_length = self.controller_model.arm_length
        self.observer_model = model_from_params(config.node("disturbance_observer"))
        self.roundtrip = (ops is SCALAR) if message_roundtrip is None else message_roundtrip
        # The sensor model (quad_plant.sensor_noise.SensorNoise; default the plant's plant.noise.*): what the
        # controllers see. ``noise_member`` keys the draws (0 for one run, the member indices of a batch).
        self.noise = noise_from_params(plant_values) if noise is None else noise
        self.noise_member = noise_member
        self.observer_telemetry = config.node("disturbance_observer")["torque_source"] == "telemetry"
        self.tick = 0
        self.acceleration_command = (0.0, 0.0, 0.0)
        self.held_command = None  # (u1, u2, u3, u4) as the plant and observer received it
        self.status = None

    def _switcher(self, registry, node: str, dt: float) -> LawSwitcher:
        return LawSwitcher(registry, NODE_BY_NAME[node].full_schema, self.config.node(node), self.ops, dt=dt)

    def _switch(self, switcher: LawSwitcher, node: str, k: int, t: float, previous=None, inputs=None,
                align: bool = True):
        """As the node's apply_switch: the record of a switch that took effect (a refused one is only kept
        in ``switches``), else None."""
        switcher.due(t)
        record = switcher.apply_pending(k, previous, inputs, align)
        if record is None:
            return None
        self.switches.append({"node": node, "time": t, **record})
        return None if "refused" in record else record

    def measure(self) -> tuple[VehicleState, VehicleState]:
        """(what the controllers see, the true state as the log keeps it) at this tick."""
        state = VehicleState(*self.plant.state)
        if not self.noise.active:
            m = measured(state) if self.roundtrip else state
            return m, m
        ops = self.ops
        fields = state_to_odometry(state, ops)
        noisy = self.noise.odometry(fields, self.noise.errors(self.tick, self.noise_member), ops)
        return odometry_to_state(noisy, ops), (odometry_to_state(fields, ops) if self.roundtrip else state)

    def step(self) -> tuple:
        """One tick; returns the tick's signals in :data:`quad_common.metrics.SIGNALS` order."""
        k = self.tick
        t = self.timing.tick_time(k)
        m, truth = self.measure()
        ref = self.reference.evaluate(t)
        if self.roundtrip:
            ref = reference_roundtrip(ref)
        if self.timing.is_outer_tick(k):
            vx, vy, vz = self.acceleration_command
            z_inputs, xy_inputs = altitude_inputs(m, ref), position_inputs(m, ref)
            if k > 0:  # the outer period that just ended, as /quad/cmd/accel_unallocated carries it
                unallocated = self.inner.outer_feedback()
                self.altitude.active.anti_windup(unallocated[2])
                self.position.active.anti_windup(unallocated[:2])
            self._switch(self.altitude, "altitude_controller", k, t, None if k == 0 else vz, z_inputs)
            self._switch(self.position, "position_controller", k, t, None if k == 0 else (vx, vy), xy_inputs)
            vz = self.altitude.active.update(z_inputs, self.outer_dt)
            vx, vy = self.position.active.update(xy_inputs, self.outer_dt)
            self.acceleration_command = (vx, vy, vz)
        if self.observer_telemetry:  # the rotor speeds at t_k, as /quad/rotor_speeds stamped t_k carries them
            applied = rotor_inputs(self.observer_model, self.ops, *self.plant.rotor_speeds)
            estimate_inputs = observer_inputs(m, self.observer_model, applied=applied, ops=self.ops)
        else:  # the command held over [t_{k-1}, t_k] (none at tick 0)
            estimate_inputs = observer_inputs(m, self.observer_model, command=self.held_command, ops=self.ops)
        estimate = self.observer.update(estimate_inputs, self.dt)
        if self._switch(self.attitude, "attitude_controller", k, t, self.inner.last_output, self.inner.law_inputs,
                        align=False) is not None:
            self.inner.switch_law(self.attitude.active)  # aligned inside, once the setpoint is known
            self.inner.use_observer = self.attitude.values["use_observer"]
        command = self.inner.update((m.phi, m.theta, m.psi), (m.phi_dot, m.theta_dot, m.psi_dot),
                                    self.acceleration_command, (ref.psi, ref.psi_dot, ref.psi_ddot), estimate)
        if self.roundtrip:
            # The wrench message: the plant and the observer each convert it with their own arm length.
            wrench = inputs_to_wrench(self.arm_length, *command)
            command = wrench_to_inputs(self.plant.params.arm_length, wrench)
            self.held_command = wrench_to_inputs(self.observer_model.arm_length, wrench)
        else:
            self.held_command = command
        self.plant.step(t, self.dt, *command)
        self.tick = k + 1
        sp = self.inner.setpoint
        # The plant evaluated D(t_k) at the start of its step: log that value instead of a second evaluation.
        return (t, *truth, ref.x, ref.y, ref.z, ref.psi, ref.x_dot, ref.y_dot, ref.z_dot, ref.psi_dot,
                ref.x_ddot, ref.y_ddot, ref.z_ddot, ref.psi_ddot, sp.angles[0], sp.angles[1],
                *self.acceleration_command, *command, *estimate, *self.plant.disturbance_value,
                *self.plant.rotor_speeds)

    def check(self):
        """The plant's limit status after the last step (None / codes array), or a command fault."""
        status = check_limits(self.plant.state, self.limits, self.ops)
        if self.ops is SCALAR and status is None and not all(map(math.isfinite, self.plant.commanded_inputs)):
            return NON_FINITE_COMMAND
        return status


@dataclass
class SimulationResult:
    log: dict[str, np.ndarray]
    status: str
    end_time: float
    wall_time_s: float
    ticks: int
    extra: dict = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        return self.end_time / self.wall_time_s if self.wall_time_s > 0 else math.inf


def simulate(config: RunConfig, duration: float | None = None, progress=None,
             message_roundtrip: bool | None = None) -> SimulationResult:
    """Run one scenario in-process (scalar path) and return the full signal log."""
    cascade = Cascade(config, message_roundtrip=message_roundtrip)
    plant_values = config.node("plant")
    cascade.plant.reset(plant_values["initial_state"])
    duration = plant_values["duration_s"] if duration is None else duration
    ticks = int(round(duration * cascade.timing.inner_rate_hz))
    rows = []
    status = COMPLETED
    start = time.perf_counter()
    for k in range(ticks):
        rows.append(cascade.step())
        fault = cascade.check()
        if fault is not None:
            status = fault
            break
        if progress is not None and k % 1000 == 0:
            progress(cascade.timing.tick_time(k + 1), time.perf_counter() - start)
    wall = time.perf_counter() - start
    columns = np.array(rows, dtype=float).T if rows else np.zeros((len(SIGNALS), 0))
    log = {name: columns[i] for i, name in enumerate(SIGNALS)}
    return SimulationResult(log, status, cascade.timing.tick_time(cascade.tick), wall, cascade.tick,
                            extra={"infeasible_commands": cascade.inner.infeasible_commands})
