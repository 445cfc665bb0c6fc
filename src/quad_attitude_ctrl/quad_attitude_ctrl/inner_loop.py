"""The inner loop of Fig. 2 as one pure object: eqs (9)-(11), the command filter and the attitude law.

It runs every tick. Vx, Vy, Vz arrive from the outer loop and are held between outer samples; psi_d and
its derivatives are evaluated at every inner tick (holding psi_d at the outer rate was measured to raise
the yaw error about 40 times). The attitude node and the in-process simulator both drive this class, so
their behaviour cannot drift apart.

With an allocator (``attitude_controller.allocation: prioritized``, quad_attitude_ctrl.allocation) the
command it returns is what the rotors can deliver; the attitude law's anti-windup sees the torque it
could not get in the same tick, and the outer loops' share, the part of (Vx, Vy, Vz) not realized
(the Vz clip and tilt limit of eqs 9-11 and a thrust the allocation changed), is averaged over each
outer period for :meth:`InnerLoop.outer_feedback`. Without one (``none``) the command is the law's and
the feedback is zero, as the paper has it.

The desired-angle filters' accelerations are bounded by the roll and pitch authority the commanded thrust
leaves (``command_filter.authority_share``, docs/paper-notes.md T17): the attitude law is given set-points
the rotors can follow.
"""

from __future__ import annotations

from typing import NamedTuple

from quad_attitude_ctrl.allocation import roll_pitch_authority, unallocated_acceleration
from quad_attitude_ctrl.command_filter import CommandFilter, CommandFilterGains
from quad_attitude_ctrl.mapping import MappingLimits, thrust_and_attitude
from quad_common.law_api import AttitudeInputs
from quad_common.mathops import SCALAR
from quad_common.model import QuadrotorParams, commanded_rotor_relative_speed


class AttitudeSetpoint(NamedTuple):
    """Filtered desired attitude and its derivatives, as the law used them."""

    angles: tuple[float, float, float]
    rates: tuple[float, float, float]
    accelerations: tuple[float, float, float]


class InnerLoop:
    def __init__(self, model: QuadrotorParams, limits: MappingLimits, filter_gains: CommandFilterGains,
                 law, dt: float, ops=SCALAR, use_observer: bool = True, allocator=None):
        self.model = model
        self.use_observer = use_observer
        self.limits = limits
        self.law = law
        self.allocator = allocator  # a RotorAllocator, or None (allocation: none)
        self.ops = ops
        self.dt = dt
        self.filter_gains = filter_gains
        self.filters = (CommandFilter(filter_gains, dt, ops), CommandFilter(filter_gains, dt, ops))
        self.reset()

    def reset(self) -> None:
        for f in self.filters:
            f.reset()
        self.law.reset()
        self.rotor_relative_speed = 0.0  # Omega_r of the previous command
        self.setpoint = None
        self.next_law = None  # a law switched to, taking over at the next update
        self.last_output = None  # (u2, u3, u4) of the previous tick, as the law computed them
        self.law_inputs = None  # the AttitudeInputs of the last tick
        self.applied_acceleration = (0.0, 0.0, 0.0)
        self.allocation = None  # the last tick's quad_attitude_ctrl.allocation.Allocation (with an allocator)
        self.infeasible_commands = 0  # ticks whose command the allocator had to replace or raise (scalar runs)
        self._unallocated_sum = (0.0, 0.0, 0.0)  # (Vx, Vy, Vz) not realized, summed since outer_feedback
        self._unallocated_ticks = 0

    def switch_law(self, law) -> None:
        """Run ``law`` from the next tick on, aligned to the current law's last output (bumpless)."""
        self.next_law = law

    def update(self, eta, omega, acceleration_command, psi_reference, disturbance_estimate):
        """One tick. ``acceleration_command`` = (Vx, Vy, Vz), ``psi_reference`` = (psi_d, psi_d', psi_d'').

        Returns the paper's inputs (u1, u2, u3, u4)."""
        m = self.model
        vx, vy, vz = acceleration_command
        psi_d, psi_d_dot, psi_d_ddot = psi_reference
        u1, phi_cmd, theta_cmd, vx, vy, vz = thrust_and_attitude(m.mass, m.gravity, vx, vy, vz, psi_d,
                                                                 self.limits, self.ops)
        if not self.use_observer:
            disturbance_estimate = (0.0, 0.0, 0.0)
        roll_limit, pitch_limit = self._angular_acceleration_limits(u1, disturbance_estimate)
        phi_d, phi_d_dot, phi_d_ddot = self.filters[0].update(phi_cmd, roll_limit)
        theta_d, theta_d_dot, theta_d_ddot = self.filters[1].update(theta_cmd, pitch_limit)
        self.setpoint = AttitudeSetpoint((phi_d, theta_d, psi_d), (phi_d_dot, theta_d_dot, psi_d_dot),
                                         (phi_d_ddot, theta_d_ddot, psi_d_ddot))
        self.applied_acceleration = (vx, vy, vz)
        law_inputs = self.law_inputs = AttitudeInputs(
            tuple(eta), tuple(omega), self.setpoint.angles, self.setpoint.rates, self.setpoint.accelerations,
            tuple(disturbance_estimate), self.rotor_relative_speed)
        if self.next_law is not None:
            if self.last_output is not None:
                self.next_law.align(self.last_output, law_inputs)
            self.law, self.next_law = self.next_law, None
        u2, u3, u4 = self.law.update(law_inputs, self.dt)
        self.last_output = (u2, u3, u4)
        command = (u1, u2, u3, u4)
        if self.allocator is not None:
            command = self._allocate(command, acceleration_command)
        self.rotor_relative_speed = commanded_rotor_relative_speed(m, *command, self.ops)
        return command

    def _angular_acceleration_limits(self, u1, disturbance_estimate):
        """The bounds of the roll and pitch filters' accelerations (None, None: unbounded), docs/paper-notes.md
        T17: a share of what the rotors can give at the commanded thrust, less the disturbance estimate the
        law compensates, and never below a quarter of that share (a disturbance estimate beyond the rotors'
        authority must not freeze the set-point)."""
        share = self.filter_gains.authority_share
        if share == 0.0:
            return None, None
        ops = self.ops
        return tuple(ops.maximum(share * authority - abs(d), 0.25 * share * authority)
                     for authority, d in zip(roll_pitch_authority(self.model, u1, ops), disturbance_estimate[:2]))

    def _allocate(self, command, acceleration_command):
        ops = self.ops
        allocation = self.allocation = self.allocator.allocate(*command)
        if ops.name == "scalar" and allocation.infeasible:
            self.infeasible_commands += 1
        self.law.anti_windup(allocation.excess[1:])
        unallocated = unallocated_acceleration(acceleration_command, self.applied_acceleration, command[0],
                                               allocation.inputs[0], self.model.gravity)
        self._unallocated_sum = tuple(total + ops.where(ops.isfinite(u), u, 0.0)
                                      for total, u in zip(self._unallocated_sum, unallocated))
        self._unallocated_ticks += 1
        return allocation.inputs

    def outer_feedback(self):
        """The mean (Vx, Vy, Vz) commanded - realized since the last call (zeros without an allocator or
        a tick): what the outer laws' ``anti_windup`` gets at the next outer tick."""
        n = self._unallocated_ticks
        mean = tuple(total / n for total in self._unallocated_sum) if n else (0.0, 0.0, 0.0)
        self._unallocated_sum, self._unallocated_ticks = (0.0, 0.0, 0.0), 0
        return mean
