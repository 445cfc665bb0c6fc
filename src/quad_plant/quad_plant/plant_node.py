"""The plant node: owns simulation time, integrates the vehicle, publishes /clock and the state.

Lockstep (default): publish the state stamped t_k, wait for the wrench stamped t_k, integrate
[t_k, t_k+1], repeat; start only once every node of the run is connected and ready. Real time: a
wall-clock timer steps the plant with whatever command arrived last (nobody waits).

Failsafe (docs/faults.md): once a first command has arrived, no command for the awaited tick within
``failsafe.deadline_s`` of wall time (real time: no new command within ``failsafe.realtime_deadline_s``,
short because the vehicle flies on the stale command meanwhile) means a node is lost. The plant then
stops waiting and ticks on its own on a wall-clock timer at the tick rate: it holds the last good
command for ``failsafe.hold_s`` of simulation time, applies level-hover thrust m g with zero torques
for ``failsafe.hover_s``, and ends the run with ``node_lost``, naming the node the stall reports point
at (quad_common.node_support.suspect_node). The failsafe is one-way: a command that arrives late does
not resume lockstep. A rejected (implausible) command is replaced by the last good one for its tick.
"""

from __future__ import annotations

import time

from quad_common import messages
from quad_common.frames import VehicleState, state_to_odometry, wrench_from_values, wrench_to_inputs
from quad_common.node_support import EXIT_FAULT, QuadNode, main_for, suspect_node
from quad_common.topics import CLOCK, DIAGNOSTICS, DISTURBANCE, IMU, ODOM, ODOM_OUTER, WRENCH
from quad_plant.dynamics import check_limits
from quad_plant.params import PLANT_SCHEMA, limits_from_params, plant_from_params


class PlantNode(QuadNode):
    def __init__(self):
        super().__init__("plant", PLANT_SCHEMA)
        v = self.params
        self.plant = plant_from_params(v)
        self.plant.reset(v["initial_state"])
        self.limits = limits_from_params(v)
        self.total_ticks = int(round(v["duration_s"] * self.timing.inner_rate_hz))
        self.tick = 0
        self.started = False
        self.ready_nodes: set[str] = set()
        self.latest_inputs = (self.plant.params.mass * self.plant.params.gravity, 0.0, 0.0, 0.0)
        self.pub_clock = self.publisher(CLOCK)
        self.pub_odom = self.publisher(ODOM)
        self.pub_odom_outer = self.publisher(ODOM_OUTER)
        self.pub_imu = self.publisher(IMU)
        self.pub_disturbance = self.publisher(DISTURBANCE)
        # One message per topic, refilled every tick (quad_common.messages, ``out``).
        self._clock_msg = self._odom_msg = self._imu_msg = self._disturbance_msg = None
        self.subscribe(WRENCH, self.on_wrench, on_rejected=self.on_rejected_wrench)
        self.subscribe(DIAGNOSTICS, self.on_diagnostics)
        self.has_command = False
        self.hover_inputs = (v["model.mass"] * v["model.gravity"], 0.0, 0.0, 0.0)  # nominal model, level
        self.last_command_ns = 0  # steady clock of the last good command (real-time mode's deadline)
        self.waiting_reports: dict[str, list[str]] = {}  # node -> topics it lacks, since the last tick
        self.failsafe: dict | None = None
        self.others = set(self.graph_nodes) - {"plant", "recorder"}

    # Start-up ----------------------------------------------------------------------------------------

    def on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.message == "ready":
                self.ready_nodes.add(status.name)
            elif status.message == "waiting":
                missing = next((kv.value for kv in status.values if kv.key == "missing"), "")
                self.waiting_reports[status.name] = [t for t in missing.split(",") if t]

    def on_watch(self) -> None:
        if self.started:
            self.check_command_deadline()
            return
        waiting = sorted(self.others - self.ready_nodes)
        if not waiting and not self.unconnected():
            self.started = True
            self.report("ok", "started", ticks=self.total_ticks)
            self.get_logger().info(f"started: {self.total_ticks} ticks")  # quad run reads this line
            self.arm_deadline()
            self.tick_wall_start_ns = self.last_progress_print_ns = self._steady.now().nanoseconds
            self.publish_state(0)
            if not self.lockstep:
                self.create_timer(self.timing.dt, self.realtime_tick, clock=self._steady)
            return
        waited_s = (self._steady.now().nanoseconds - self._created_ns) * 1e-9
        if waited_s > self.params["graph.startup_timeout_s"]:
            self.finish("startup_timeout", f"after {waited_s:.1f} s: nodes not ready: {waiting or 'none'}; "
                        f"unconnected publishers: {self.unconnected() or 'none'}", EXIT_FAULT)

    def waiting_for(self) -> list[str]:
        return [f"{WRENCH.name} stamped tick {self.tick}"]

    # Ticks -------------------------------------------------------------------------------------------

    def publish_state(self, k: int) -> None:
        ns = self.timing.tick_time_ns(k)
        t = self.timing.tick_time(k)
        s = VehicleState(*self.plant.state)
        fields = state_to_odometry(s)
        if self.timing.is_outer_tick(k) or k >= self.total_ticks:
            # /clock at the outer rate (as `ros2 bag play --clock` publishes at a fixed rate): every node's
            # time source wakes on it, and lockstep itself runs on message stamps, not on the clock.
            self._clock_msg = messages.clock_msg(ns, out=self._clock_msg)
            self.publish(self.pub_clock, self._clock_msg)
        odom = self._odom_msg = messages.odometry_msg(fields, ns, out=self._odom_msg)
        self.publish(self.pub_odom, odom)
        if self.timing.is_outer_tick(k):
            self.publish(self.pub_odom_outer, odom)
        disturbance = self.plant.disturbance.evaluate(t) if self.plant.disturbance is not None else (0.0,) * 6
        self._disturbance_msg = messages.disturbance_msg(ns, disturbance, out=self._disturbance_msg)
        self.publish(self.pub_disturbance, self._disturbance_msg)
        specific_force = self.plant.specific_force(disturbance)
        self._imu_msg = messages.imu_msg(fields, specific_force, ns, out=self._imu_msg)
        self.publish(self.pub_imu, self._imu_msg)

    def on_wrench(self, msg) -> None:
        inputs = wrench_to_inputs(self.plant.params.arm_length, wrench_from_values(msg.values))
        if self.failsafe is not None:
            return  # one-way: a late command does not resume the run
        if not self.lockstep:
            self.latest_inputs, self.has_command = inputs, True
            self.last_command_ns = time.monotonic_ns()
            return
        k = self.tick_of(msg)
        if k != self.tick or not self.started or self.status is not None:
            return  # not the command this tick waits for (a late duplicate, or after the end)
        self.latest_inputs, self.has_command = inputs, True  # what the failsafe would hold
        self.advance(inputs)

    def on_rejected_wrench(self, msg) -> None:
        """An implausible command (counted and reported already): its tick runs on the last good one."""
        if self.lockstep and self.failsafe is None and self.started and self.status is None \
                and self.tick_of(msg) == self.tick:
            self.advance(self.latest_inputs)

    def realtime_tick(self) -> None:
        if self.status is not None:
            return
        if self.failsafe is not None:
            self.failsafe_step()
        else:
            self.advance(self.latest_inputs)

    # Failsafe ----------------------------------------------------------------------------------------

    def check_command_deadline(self) -> None:
        """On the watchdog: has the command stopped for longer than failsafe.deadline_s?"""
        if self.failsafe is not None or self.status is not None or not self.has_command:
            return
        since_ns = self._last_progress_ns if self.lockstep else self.last_command_ns
        idle_s = (time.monotonic_ns() - since_ns) * 1e-9
        if idle_s > self.command_deadline_s:
            self.start_failsafe(idle_s)

    @property
    def command_deadline_s(self) -> float:
        """Lockstep: simulated time stands still while the plant waits, so the deadline can be long. Real
        time: the vehicle keeps flying on the stale command meanwhile, so it must be short."""
        return self.params["failsafe.deadline_s" if self.lockstep else "failsafe.realtime_deadline_s"]

    def start_failsafe(self, idle_s: float) -> None:
        suspect = suspect_node(WRENCH.name, self.waiting_reports)
        self.failsafe = {"tick": self.tick, "time_s": self.timing.tick_time(self.tick), "idle_s": round(idle_s, 3),
                         "suspect": suspect, "suspect_at_deadline": suspect, "waiting": dict(self.waiting_reports),
                         "hold_s": self.params["failsafe.hold_s"], "hover_s": self.params["failsafe.hover_s"]}
        self.running = False  # the input deadline no longer applies: nothing is awaited any more
        detail = (f"no {WRENCH.name} for tick {self.tick} within {self.command_deadline_s} s; "
                  f"suspect {suspect}")
        self.get_logger().error(f"failsafe at t = {self.failsafe['time_s']:.4f} s: {detail}")
        self.report("error", "failsafe", tick=self.tick, suspect=suspect, detail=detail)
        self.failsafe["detail"] = detail
        if self.lockstep:  # it no longer waits: it ticks on its own, at the tick rate
            self.create_timer(self.timing.dt, self.failsafe_step, clock=self._steady)

    def final_suspect(self) -> str:
        """The detail of node_lost: the suspect again, from every stall report received until now (a
        report that was still in flight when the failsafe started counts too)."""
        suspect = suspect_node(WRENCH.name, self.waiting_reports)
        self.failsafe.update(suspect=suspect, waiting=dict(self.waiting_reports))
        return (f"no {WRENCH.name} for tick {self.failsafe['tick']} within {self.command_deadline_s} s; "
                f"suspect {suspect}")

    def failsafe_step(self) -> None:
        if self.status is not None:
            return
        elapsed = self.timing.tick_time(self.tick) - self.failsafe["time_s"]
        hold, hover = self.params["failsafe.hold_s"], self.params["failsafe.hover_s"]
        if elapsed >= hold + hover - 0.5 * self.timing.dt:
            self.finish("node_lost", f"{self.final_suspect()}; held the last command {hold} s, "
                        f"hovered {hover} s", EXIT_FAULT)
            return
        self.advance(self.latest_inputs if elapsed < hold - 0.5 * self.timing.dt else self.hover_inputs)

    def advance(self, inputs) -> None:
        k = self.tick
        self.plant.step(self.timing.tick_time(k), self.timing.dt, *inputs)
        self.tick = k + 1
        self.progress(k)
        if self.waiting_reports and self.failsafe is None:
            self.waiting_reports.clear()  # reports describe one stall; this tick ended it
        if self.tick % 250 == 0:
            self.log_progress()
        fault = check_limits(self.plant.state, self.limits)
        self.publish_state(self.tick)
        if fault is not None:
            self.finish(fault, f"at t = {self.timing.tick_time(self.tick):.4f} s", EXIT_FAULT)
        elif self.tick >= self.total_ticks:
            if self.failsafe is not None:  # the end came during the failsafe: the run still lost a node
                self.finish("node_lost", f"{self.final_suspect()}; the run's end came during the failsafe",
                            EXIT_FAULT)
            else:
                self.finish("completed", f"{self.tick} ticks")

    def run_wall_time_s(self) -> float | None:
        if not self.started:
            return None
        return (self._steady.now().nanoseconds - self.tick_wall_start_ns) * 1e-9

    def log_progress(self) -> None:
        now = self._steady.now().nanoseconds
        if now - self.last_progress_print_ns < 500_000_000:
            return
        self.last_progress_print_ns = now
        t, wall = self.timing.tick_time(self.tick), self.run_wall_time_s()
        self.get_logger().info(f"progress t={t:.2f} s rtf={t / wall if wall else 0.0:.2f}")

    def finish(self, status, detail="", exit_code=0) -> None:
        self.final_wall_time_s = self.run_wall_time_s()
        super().finish(status, detail, exit_code)

    def summary(self) -> dict:
        return {**super().summary(), "ticks": self.tick, "end_time_s": self.timing.tick_time(self.tick),
                "failsafe": self.failsafe,
                "run_wall_time_s": getattr(self, "final_wall_time_s", None) or self.run_wall_time_s()}


main = main_for(PlantNode)

if __name__ == "__main__":
    main()
