"""The inner loop of Fig. 2 as one pure object: eqs (9)-(11), the command filter and the attitude law.

It runs every tick. Vx, Vy, Vz arrive from the outer loop and are held between outer samples; psi_d and
its derivatives are evaluated at every inner tick (holding psi_d at the outer rate was measured to raise
the yaw error about 40 times). The attitude node and the in-process simulator both drive this class, so
their behaviour cannot drift apart.
"""

from __future__ import annotations

from typing import NamedTuple

from quad_attitude_ctrl.command_filter import CommandFilter, CommandFilterGains
from quad_attitude_ctrl.mapping import MappingLimits, thrust_and_attitude
from quad_common.mathops import SCALAR
from quad_common.model import QuadrotorParams, commanded_rotor_relative_speed


class AttitudeSetpoint(NamedTuple):
    """Filtered desired attitude and its derivatives, as the law used them."""

    angles: tuple[float, float, float]
    rates: tuple[float, float, float]
    accelerations: tuple[float, float, float]


class InnerLoop:
    def __init__(self, model: QuadrotorParams, limits: MappingLimits, filter_gains: CommandFilterGains,
                 law, dt: float, ops=SCALAR, use_observer: bool = True):
        self.model = model
        self.use_observer = use_observer
        self.limits = limits
        self.law = law
        self.ops = ops
        self.dt = dt
        self.filters = (CommandFilter(filter_gains, dt), CommandFilter(filter_gains, dt))
        self.reset()

    def reset(self) -> None:
        for f in self.filters:
            f.reset()
        self.law.reset()
        self.rotor_relative_speed = 0.0  # Omega_r of the previous command
        self.setpoint = None
        self.next_law = None  # a law switched to, taking over at the next update
        self.last_output = None  # (u2, u3, u4) of the previous tick
        self.applied_acceleration = (0.0, 0.0, 0.0)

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
        phi_d, phi_d_dot, phi_d_ddot = self.filters[0].update(phi_cmd)
        theta_d, theta_d_dot, theta_d_ddot = self.filters[1].update(theta_cmd)
        self.setpoint = AttitudeSetpoint((phi_d, theta_d, psi_d), (phi_d_dot, theta_d_dot, psi_d_dot),
                                         (phi_d_ddot, theta_d_ddot, psi_d_ddot))
        self.applied_acceleration = (vx, vy, vz)
        if not self.use_observer:
            disturbance_estimate = (0.0, 0.0, 0.0)
        law_inputs = (eta, omega, self.setpoint.angles, self.setpoint.rates, self.setpoint.accelerations,
                      disturbance_estimate, self.rotor_relative_speed)
        if self.next_law is not None:
            if self.last_output is not None:
                self.next_law.align(self.last_output, *law_inputs)
            self.law, self.next_law = self.next_law, None
        u2, u3, u4 = self.law.update(*law_inputs, self.dt)
        self.last_output = (u2, u3, u4)
        self.rotor_relative_speed = commanded_rotor_relative_speed(m, u1, u2, u3, u4, self.ops)
        return u1, u2, u3, u4
