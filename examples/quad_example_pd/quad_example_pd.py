"""An attitude law as a plugin: PD on the Euler angles with the nominal model's drift cancelled.

Per axis i (phi, theta, psi), e = eta - eta_d (yaw wrapped), e' = Omega - eta_d':

    u_i = a_i^-1 [ -f_i(Omega) + eta_d''_i - kp_i e_i - kd_i e'_i ]

so that e'' = -kd e' - kp e + D (the disturbance of eqs 4-6 stays: no observer, no integrator). It has no
state: align, anti_windup and set_gains have nothing to keep.
"""

from dataclasses import dataclass

from quad_common.gains import Gains, gain
from quad_common.law_api import AttitudeInputs, LawSpec
from quad_common.model import rotational_drift


@dataclass(frozen=True)
class PDGains(Gains):
    kp: tuple = gain((400.0, 400.0, 100.0), "angle gain kp (phi, theta, psi)", unit="1/s^2", low=0.0, low_open=True)
    kd: tuple = gain((40.0, 40.0, 20.0), "rate gain kd (phi, theta, psi)", unit="1/s", low=0.0)


class AttitudePD:
    def __init__(self, gains: PDGains, coefficients, ops):
        self.gains, self.coefficients, self.ops = gains, coefficients, ops
        self.inverse_gain = (1.0 / coefficients.a1, 1.0 / coefficients.a2, 1.0 / coefficients.a3)

    def update(self, inputs: AttitudeInputs, dt):
        g, w = self.gains, inputs.omega
        drift = rotational_drift(self.coefficients, w[0], w[1], w[2], inputs.rotor_relative_speed)
        out = []
        for i in range(3):
            e = inputs.eta[i] - inputs.eta_d[i]
            e = self.ops.wrap(e) if i == 2 else e
            accel = -drift[i] + inputs.eta_d_ddot[i] - g.kp[i] * e - g.kd[i] * (w[i] - inputs.eta_d_dot[i])
            out.append(self.inverse_gain[i] * accel)
        return tuple(out)

    def reset(self):
        pass

    def align(self, previous_output, inputs):
        pass

    def anti_windup(self, excess):
        pass

    def set_gains(self, gains):
        self.gains = gains


LAW = LawSpec("pd", "PD on the Euler angles with drift cancellation (example plugin)", PDGains,
              lambda gains, context: AttitudePD(gains, context.coefficients, context.ops))
