"""The plant node: owns simulation time, integrates the vehicle, publishes /clock and the state.

Lockstep (default): publish the state stamped t_k, wait for the wrench stamped t_k, integrate
[t_k, t_k+1], repeat; start only once every node of the run is connected and ready. Real time: a
wall-clock timer steps the plant with whatever command arrived last (nobody waits).

Every tick it publishes, stamped t_k: the odometry (a measurement with plant.noise.* on, and then the
true state on /quad/ground_truth as well), the IMU, the true disturbance and the rotor telemetry
(JointState: the rotor speeds at t_k; without motor lag the speeds held over [t_k-1, t_k]).

Failsafe (docs/faults.md): once a first command has arrived, the plant stops trusting the graph when

* no command for the awaited tick comes within ``failsafe.deadline_s`` of wall time (real time: no new
  command within ``failsafe.realtime_deadline_s``, short because the vehicle flies on the stale command
  meanwhile): ``node_lost``, naming the node the stall reports point at (suspect_node), or the plant
  itself when it was the one that did not run;
* ``graph.rejection_limit`` commands in a row are rejected (implausible, non-finite, undecodable):
  ``input_rejected``, naming the command's publisher;
* a node reports an input lost (``input_lost``: rejected tick after tick, or, in real time, stale: a
  dead outer loop whose last Vz the attitude node would otherwise fly on): ``node_lost`` (stale) or
  ``input_rejected``, naming that input's publisher; or its law failing tick after tick (``law_lost``):
  ``law_failed``, naming the node.

It then stops waiting and ticks on its own on a wall-clock timer at the tick rate: it holds the last good
command for ``failsafe.hold_s`` of simulation time, applies level-hover thrust m g with zero torques for
``failsafe.hover_s``, and ends the run with that status. The failsafe is one-way: a command that arrives
late does not resume lockstep. A rejected command is replaced by the last good one for its tick, after
STAND_IN_WAIT_S in lockstep (a plausible command of the same tick that arrives meanwhile wins). Time the
plant itself did not run (SIGSTOP, starved) does not count against the deadlines.
"""

from __future__ import annotations

import time

from quad_common import messages
from quad_common.deadlines import DeadlineMonitor
from quad_common.frames import OdometryFields, VehicleState, state_to_odometry, wrench_from_values, wrench_to_inputs
from quad_common.node_runner import EXIT_FAULT, main_for
from quad_common.node_support import QuadNode
from quad_common.node_watchdog import STAND_IN_WAIT_S, suspect_node
from quad_common.shared_params import STALL_REPORT_FRACTION
from quad_common.topics import (
    CLOCK,
    DIAGNOSTICS,
    DISTURBANCE,
    GROUND_TRUTH,
    IMU,
    ODOM,
    ODOM_OUTER,
    ROTOR_SPEEDS,
    WRENCH,
)
from quad_common.validation import IMU_FIELDS, ODOMETRY_FIELDS, ROTOR_FIELDS, WRENCH_FIELDS
from quad_plant.dynamics import check_limits
from quad_plant.params import PLANT_SCHEMA, limits_from_params, noise_from_params, plant_from_params

#: Real time: at most this many ticks run back to back in one timer call when the plant is behind (the rest
#: on the next calls), so the executor still serves the commands in between.
REALTIME_CATCH_UP_MAX = 5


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
        self.pub_rotors = self.publisher(ROTOR_SPEEDS)
        self.noise = noise_from_params(v)
        # The true state only when the odometry is a measurement (the default graph pays nothing for it).
        self.pub_truth = self.publisher(GROUND_TRUTH) if self.noise.active else None
        # One encoder per topic: the message serialized once, restamped and refilled in its bytes every
        # tick (quad_common.cdr.Encoder; a fifth of rclpy's cost of converting a message object).
        zero = OdometryFields((0.0,) * 3, (0.0, 0.0, 0.0, 1.0), (0.0,) * 3, (0.0,) * 3)
        odom, imu = messages.odometry_msg(zero, 0), messages.imu_msg(zero, (0.0,) * 3, 0)
        if self.noise.active:  # the measurement's covariances (REP-145); the truth's stay 0
            messages.set_covariances(odom, *self.noise.odometry_covariance())
            messages.set_covariances(imu, *self.noise.imu_covariance())
        self._odom_raw = messages.encoder(odom, ODOMETRY_FIELDS)
        self._truth_raw = messages.encoder(messages.odometry_msg(zero, 0), ODOMETRY_FIELDS)
        self._imu_raw = messages.encoder(imu, IMU_FIELDS)
        self._clock_raw = messages.encoder(messages.clock_msg(0), ())
        self._disturbance_raw = messages.encoder(messages.disturbance_msg(0, (0.0,) * 6), WRENCH_FIELDS)
        self._rotors_raw = messages.encoder(messages.rotor_speeds_msg(0, (0.0,) * 4), ROTOR_FIELDS)
        self.subscribe(WRENCH, self.on_wrench, on_rejected=self.on_rejected_wrench)
        self.subscribe(DIAGNOSTICS, self.on_diagnostics)
        self.has_command = False
        self.hover_inputs = (v["model.mass"] * v["model.gravity"], 0.0, 0.0, 0.0)  # nominal model, level
        self.last_command_ns = 0  # steady clock of the last good command (real-time mode's deadline)
        self.waiting_reports: dict[str, list[str]] = {}  # node -> topics it lacks, since the last tick
        self.failsafe: dict | None = None
        self.others = set(self.graph_nodes) - {"plant", "recorder"}
        self._stand_in: tuple[int, int] | None = None  # (tick, arrival ns) of a rejected command's stand-in
        self._rejected_in_row = 0  # commands rejected in a row (lockstep: ticks flown on a stand-in)
        self._own_stall_ns = 0  # how long the plant itself did not run since its last tick
        self.command_gap_max_s = 0.0  # real time: the longest wall time between two good commands
        # How late each tick ran against the wall clock (quad_common.deadlines): in real time against its due
        # time, in lockstep against one period per round trip.
        self.deadlines = DeadlineMonitor(self.timing.tick_time_ns(1), round(v["graph.deadline_miss_s"] * 1e9),
                                         paced=not self.lockstep, catch_up=v["graph.realtime_catch_up"])

    # Start-up ----------------------------------------------------------------------------------------

    def on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.message == "ready":
                self.ready_nodes.add(status.name)
                self.note_optional_subscriptions(status)
            elif status.message == "waiting":
                missing = next((kv.value for kv in status.values if kv.key == "missing"), "")
                self.waiting_reports[status.name] = [t for t in missing.split(",") if t]
            elif status.message in ("input_lost", "law_lost"):
                self.on_lost_report(status.name, status.message, {kv.key: kv.value for kv in status.values})

    def on_lost_report(self, node: str, message: str, values: dict) -> None:
        """A node says an input of its own (or its law) is gone: the vehicle would fly on stale or held
        values, so the failsafe starts, naming the input's publisher (or the node whose law failed)."""
        if not self.started or self.failsafe is not None or self.status is not None or not self.has_command:
            return
        if message == "law_lost":
            self.start_failsafe("law_failed", node, f"{node}'s law {values.get('law', '')} failed "
                                f"{values.get('streak', '')} ticks in a row ({values.get('reason', '')})")
            return
        publisher = values.get("publisher", "")
        if publisher in ("plant", ""):
            return  # the plant's own topics: it knows its state, and its limits end a run that goes bad
        stale = values.get("reason", "").startswith("no new message")
        self.start_failsafe("node_lost" if stale else "input_rejected", publisher,
                            f"{node} lost its input {values.get('topic', '')} ({values.get('reason', '')}); "
                            f"suspect {publisher}")

    def on_own_stall(self, stalled_ns: int) -> None:
        self.last_command_ns += stalled_ns  # real time: the command did not stop, the plant did
        self._own_stall_ns += stalled_ns

    def on_watch(self) -> None:
        if self.started:
            self.apply_stand_in()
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
        self.deadlines.tick(k, time.monotonic_ns())
        ns = self.timing.tick_time_ns(k)
        t = self.timing.tick_time(k)
        s = VehicleState(*self.plant.state)
        fields = state_to_odometry(s)
        noise = self.noise
        errors = noise.errors(k) if noise.active else None
        if self.timing.is_outer_tick(k) or k >= self.total_ticks:
            # /clock at the outer rate (as `ros2 bag play --clock` publishes at a fixed rate): every node's
            # time source wakes on it, and lockstep itself runs on message stamps, not on the clock.
            self.publish(self.pub_clock, self._clock_raw.encode(ns))
        measured = fields if errors is None else noise.odometry(fields, errors)
        odom = self._odom_raw.encode(ns, messages.odometry_values_of(measured))
        self.publish(self.pub_odom, odom)
        if self.timing.is_outer_tick(k):
            self.publish(self.pub_odom_outer, odom)
        self.publish(self.pub_rotors, self._rotors_raw.encode(ns, self.plant.rotor_speeds))
        disturbance = self.plant.disturbance.evaluate(t) if self.plant.disturbance is not None else (0.0,) * 6
        self.publish(self.pub_disturbance, self._disturbance_raw.encode(ns, disturbance))
        specific_force = self.plant.specific_force(disturbance)  # what the plant model (paper or rotorpy) says
        orientation, rates = fields.orientation, fields.angular_body
        if errors is not None:
            orientation, rates, specific_force = noise.imu(orientation, rates, specific_force, errors)
        self.publish(self.pub_imu, self._imu_raw.encode(ns, (*orientation, *rates, *specific_force)))
        if self.pub_truth is not None:
            self.publish(self.pub_truth, self._truth_raw.encode(ns, messages.odometry_values_of(fields)))

    def on_wrench(self, msg) -> None:
        inputs = wrench_to_inputs(self.plant.params.arm_length, wrench_from_values(msg.values))
        if self.failsafe is not None:
            return  # one-way: a late command does not resume the run
        if not self.lockstep:
            now = time.monotonic_ns()
            if self.has_command and self.started:
                self.command_gap_max_s = max(self.command_gap_max_s, (now - self.last_command_ns) * 1e-9)
            self.latest_inputs, self.has_command = inputs, True
            self.last_command_ns = now
            self._rejected_in_row = 0
            return
        k = self.tick_of(msg)
        if k != self.tick or not self.started or self.status is not None:
            return  # not the command this tick waits for (a late duplicate, or after the end)
        self.latest_inputs, self.has_command = inputs, True  # what the failsafe would hold
        self._rejected_in_row = 0
        self.advance(inputs)

    def on_rejected_wrench(self, msg) -> None:
        """An implausible command (counted and reported already). Lockstep: its tick runs on the last good
        one unless a plausible command of the tick arrives within STAND_IN_WAIT_S (apply_stand_in)."""
        if self.failsafe is not None or not self.started or self.status is not None:
            return
        if not self.lockstep:
            self.count_rejected_command()
        elif self.tick_of(msg) == self.tick and (self._stand_in is None or self._stand_in[0] != self.tick):
            # A stand-in of an earlier tick is stale (a plausible command ended that tick before the
            # watchdog cleared it): this tick's rejected command arms its own. Before, the stale one kept
            # it unarmed, so the plant waited for a command that never came (rejected_command_stream
            # ended `completed` once: 2 rejections, then the graph stood until the stopped node resumed).
            self._stand_in = (self.tick, time.monotonic_ns())

    def apply_stand_in(self) -> None:
        """On the watchdog: a rejected command's tick that got no plausible command meanwhile flies on the
        last good one."""
        if self._stand_in is None:
            return
        tick, arrival = self._stand_in
        if tick != self.tick or self.failsafe is not None or self.status is not None:
            self._stand_in = None
        elif time.monotonic_ns() - arrival >= STAND_IN_WAIT_S * 1e9:
            self._stand_in = None
            if self.count_rejected_command():
                self.advance(self.latest_inputs)

    def count_rejected_command(self) -> bool:
        """One more command rejected in a row; False once that starts the failsafe."""
        self._rejected_in_row += 1
        limit = self.params["graph.rejection_limit"]
        if self._rejected_in_row >= limit:  # also before any good command: hover thrust is no control
            self.start_failsafe("input_rejected", WRENCH.publisher,
                                f"{self._rejected_in_row} {WRENCH.name} in a row rejected; suspect {WRENCH.publisher}")
            return False
        return True

    def realtime_tick(self) -> None:
        """One tick, and then, with graph.realtime_catch_up, if the plant is behind the wall clock (the timer came
        late), the ticks that are due already, back to back: the vehicle's world does not wait
        (quad_common.deadlines). Without it the timer skips the periods it missed (rcl's timers do)."""
        for _ in range(REALTIME_CATCH_UP_MAX if self.params["graph.realtime_catch_up"] else 1):
            if self.status is not None:
                return
            if self.failsafe is not None:
                self.failsafe_step()
            else:
                self.advance(self.latest_inputs)
            if not self.deadlines.is_due(self.tick, time.monotonic_ns()):
                return

    # Failsafe ----------------------------------------------------------------------------------------

    def check_command_deadline(self) -> None:
        """On the watchdog: has the command stopped for longer than failsafe.deadline_s?"""
        if self.failsafe is not None or self.status is not None or not self.has_command:
            return
        since_ns = self._last_progress_ns if self.lockstep else self.last_command_ns
        # Judged at the instant this watchdog run judged the plant's own stall (its start), not at a fresh
        # reading: a SIGSTOP that lands inside the run (the writer checks query the DDS graph) would otherwise
        # count the plant's own stop against the attitude controller; the next run sees that stall as its own.
        idle_s = (self._last_watch_ns - since_ns) * 1e-9
        if idle_s > self.command_deadline_s:
            self.start_failsafe("node_lost", None, idle_s=idle_s)

    @property
    def command_deadline_s(self) -> float:
        """Lockstep: simulated time stands still while the plant waits, so the deadline can be long. Real
        time: the vehicle keeps flying on the stale command meanwhile, so it must be short."""
        return self.params["failsafe.deadline_s" if self.lockstep else "failsafe.realtime_deadline_s"]

    def deadline_suspect(self) -> str:
        """Who stopped the commands: the plant itself if it did not run long enough for the others to wait
        on it (their stall reports then point at it), else the node the stall reports lead to."""
        if self._own_stall_ns * 1e-9 >= STALL_REPORT_FRACTION * self.params["graph.input_timeout_s"]:
            return "plant"
        return suspect_node(WRENCH.name, self.waiting_reports)

    def start_failsafe(self, status: str, suspect: str | None, detail: str | None = None,
                       idle_s: float | None = None) -> None:
        """Stop trusting the graph (see the module doc): ``status`` is how the run will end; a deadline
        (``suspect`` None) names the suspect from the stall reports."""
        from_deadline = suspect is None
        if from_deadline:
            suspect = self.deadline_suspect()
            detail = f"no {WRENCH.name} for tick {self.tick} within {self.command_deadline_s} s; suspect {suspect}"
            if suspect == "plant":
                detail += f" (the plant itself did not run for {self._own_stall_ns * 1e-9:.2f} s)"
        self.failsafe = {"status": status, "tick": self.tick, "time_s": self.timing.tick_time(self.tick),
                         "idle_s": None if idle_s is None else round(idle_s, 3), "suspect": suspect,
                         "suspect_at_deadline": suspect, "from_deadline": from_deadline,
                         "waiting": dict(self.waiting_reports), "hold_s": self.params["failsafe.hold_s"],
                         "hover_s": self.params["failsafe.hover_s"], "detail": detail}
        self.running = False  # the input deadline no longer applies: nothing is awaited any more
        self.get_logger().error(f"failsafe at t = {self.failsafe['time_s']:.4f} s: {detail}")
        self.report("error", "failsafe", tick=self.tick, suspect=suspect, status=status, detail=detail)
        # It no longer waits (lockstep) or flies on commands (real time): it ticks on its own, at the tick rate.
        if self.lockstep:
            self.create_timer(self.timing.dt, self.failsafe_step, clock=self._steady)

    def final_suspect(self) -> str:
        """The detail of the end: for a deadline, the suspect again, from every stall report received
        until now (a report that was still in flight when the failsafe started counts too)."""
        if not self.failsafe["from_deadline"]:
            return self.failsafe["detail"]
        suspect = self.deadline_suspect()
        self.failsafe.update(suspect=suspect, waiting=dict(self.waiting_reports))
        return (f"no {WRENCH.name} for tick {self.failsafe['tick']} within {self.command_deadline_s} s; "
                f"suspect {suspect}")

    def failsafe_step(self) -> None:
        if self.status is not None:
            return
        elapsed = self.timing.tick_time(self.tick) - self.failsafe["time_s"]
        hold, hover = self.params["failsafe.hold_s"], self.params["failsafe.hover_s"]
        if elapsed >= hold + hover - 0.5 * self.timing.dt:
            self.finish(self.failsafe["status"], f"{self.final_suspect()}; held the last command {hold} s, "
                        f"hovered {hover} s", EXIT_FAULT)
            return
        self.advance(self.latest_inputs if elapsed < hold - 0.5 * self.timing.dt else self.hover_inputs)

    def advance(self, inputs) -> None:
        k = self.tick
        self.plant.step(self.timing.tick_time(k), self.timing.dt, *inputs)
        self.tick = k + 1
        self._own_stall_ns = 0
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
                self.finish(self.failsafe["status"], f"{self.final_suspect()}; the run's end came during the "
                            "failsafe", EXIT_FAULT)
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
        self.get_logger().info(f"progress t={t:.2f} s rtf={t / wall if wall else 0.0:.2f} "
                               f"late={self.deadlines.misses}")

    def finish(self, status, detail="", exit_code=0) -> None:
        self.final_wall_time_s = self.run_wall_time_s()
        super().finish(status, detail, exit_code)

    def final_report_values(self) -> dict:
        """The deadline misses go out with the final status on /diagnostics (one message, as every node's)."""
        return {f"deadlines.{k}": v for k, v in self.deadlines.stats().items()} if self.started else {}

    def summary(self) -> dict:
        return {**super().summary(), "ticks": self.tick, "end_time_s": self.timing.tick_time(self.tick),
                "failsafe": self.failsafe,
                "command_gap_max_s": None if self.lockstep else round(self.command_gap_max_s, 4),
                "deadlines": self.deadlines.stats(),
                "not_ready": [] if self.started else sorted(self.others - self.ready_nodes),
                "run_wall_time_s": getattr(self, "final_wall_time_s", None) or self.run_wall_time_s()}


main = main_for(PlantNode)

if __name__ == "__main__":
    main()
