"""The quadrotor model of the paper (eqs 1-8), shared by the plant and by every model-based law.

The plant integrates these equations; the controllers and the observer evaluate the same nominal terms
(f(Omega) of eq 38, the input gains a1..a3, the mixer of eq 7). Keeping them in one module means a
controller's model and the plant's model differ only by the parameter mismatch a user asks for.

Corrections to the printed equations (see docs/paper-notes.md):
* eq (6) multiplies u4, not u2; b9 divides by Iy and b10 by Iz;
* eq (8): Vy = (c(phi) s(theta) s(psi) - s(phi) c(psi)) u1/m (the printed "+" contradicts eq 10);
* eq (7): the printed mixer has no sign alternation and cannot produce roll, pitch and yaw torques
  independently; we use u2 = Kp(w3^2 - w1^2), u3 = Kp(w4^2 - w2^2), u4 = Cd(w1^2 - w2^2 + w3^2 - w4^2);
* the quadratic rotational drag b4 phi'^2 (and b7, b10) always acts in one direction as printed; the
  default ``drag_form="signed"`` uses b4 phi'|phi'|, which opposes the motion like drag does.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

DRAG_FORMS = ("signed", "printed")


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters (SI units). Defaults: the set of the paper's reference [19] family."""

    mass: float = 0.486  # m [kg]
    gravity: float = 9.81  # g [m/s^2]
    arm_length: float = 0.25  # l [m]
    inertia_x: float = 3.8278e-3  # Ix [kg m^2]
    inertia_y: float = 3.8278e-3  # Iy [kg m^2]
    inertia_z: float = 7.6566e-3  # Iz [kg m^2]
    rotor_inertia: float = 2.8385e-5  # Jr [kg m^2]
    thrust_factor: float = 2.9842e-5  # Kp [N s^2]
    drag_torque_factor: float = 3.2320e-7  # Cd [N m s^2]
    drag_x: float = 5.5670e-4  # K_ax [N s/m]
    drag_y: float = 5.5670e-4  # K_ay [N s/m]
    drag_z: float = 6.3540e-4  # K_az [N s/m]
    drag_roll: float = 5.5670e-4  # K_aphi [N m s^2]
    drag_pitch: float = 5.5670e-4  # K_atheta [N m s^2]
    drag_yaw: float = 6.3540e-4  # K_apsi [N m s^2]
    rotor_speed_max: float = 1000.0  # w_max [rad/s]: each rotor's speed is limited to [0, w_max]
    drag_form: str = "signed"

    def scaled(self, mass_scale=1.0, inertia_scale=1.0, drag_scale=1.0) -> QuadrotorParams:
        """The same vehicle with mass, inertias (Ix, Iy, Iz) and drag factors scaled.

        Scales may be floats or NumPy arrays (one factor per batch member)."""
        return replace(
            self,
            mass=self.mass * mass_scale,
            inertia_x=self.inertia_x * inertia_scale,
            inertia_y=self.inertia_y * inertia_scale,
            inertia_z=self.inertia_z * inertia_scale,
            drag_x=self.drag_x * drag_scale,
            drag_y=self.drag_y * drag_scale,
            drag_z=self.drag_z * drag_scale,
            drag_roll=self.drag_roll * drag_scale,
            drag_pitch=self.drag_pitch * drag_scale,
            drag_yaw=self.drag_yaw * drag_scale,
        )


@dataclass(frozen=True)
class ModelCoefficients:
    """The coefficients b1..b11 and a1..a3 of eqs (1)-(6), without the Omega_r factor of b6 and b9.

    ``gyro_roll`` and ``gyro_pitch`` multiply Omega_r: b6 = gyro_roll * Omega_r, b9 = gyro_pitch * Omega_r.
    """

    b1: float
    b2: float
    b3: float
    b4: float
    b5: float
    gyro_roll: float
    b7: float
    b8: float
    gyro_pitch: float
    b10: float
    b11: float
    a1: float
    a2: float
    a3: float
    signed_drag: bool


def coefficients(p: QuadrotorParams) -> ModelCoefficients:
    if p.drag_form not in DRAG_FORMS:
        raise ValueError(f"drag_form must be one of {DRAG_FORMS}, got {p.drag_form!r}")
    return ModelCoefficients(
        b1=-p.drag_x / p.mass,
        b2=-p.drag_y / p.mass,
        b3=-p.drag_z / p.mass,
        b4=-p.drag_roll / p.inertia_x,
        b5=(p.inertia_y - p.inertia_z) / p.inertia_x,
        gyro_roll=-p.rotor_inertia / p.inertia_x,
        b7=-p.drag_pitch / p.inertia_y,
        b8=(p.inertia_z - p.inertia_x) / p.inertia_y,
        gyro_pitch=p.rotor_inertia / p.inertia_y,  # printed "/Ix": typo
        b10=-p.drag_yaw / p.inertia_z,  # printed "/Iy": typo
        b11=(p.inertia_x - p.inertia_y) / p.inertia_z,
        a1=p.arm_length / p.inertia_x,
        a2=p.arm_length / p.inertia_y,
        a3=1.0 / p.inertia_z,
        signed_drag=p.drag_form == "signed",
    )


def rotational_drift(c: ModelCoefficients, phi_dot, theta_dot, psi_dot, rotor_relative_speed=0.0):
    """f(Omega) of eq (38): the input-free part of eqs (4)-(6).

    ``rotor_relative_speed`` is Omega_r (rad/s, see :func:`rotor_relative_speed`), which sets the
    gyroscopic terms b6 theta' and b9 phi'."""
    if c.signed_drag:
        drag_roll, drag_pitch, drag_yaw = phi_dot * abs(phi_dot), theta_dot * abs(theta_dot), psi_dot * abs(psi_dot)
    else:
        drag_roll, drag_pitch, drag_yaw = phi_dot * phi_dot, theta_dot * theta_dot, psi_dot * psi_dot
    f_phi = c.b4 * drag_roll + c.b5 * psi_dot * theta_dot + c.gyro_roll * rotor_relative_speed * theta_dot
    f_theta = c.b7 * drag_pitch + c.b8 * psi_dot * phi_dot + c.gyro_pitch * rotor_relative_speed * phi_dot
    f_psi = c.b10 * drag_yaw + c.b11 * phi_dot * theta_dot
    return f_phi, f_theta, f_psi


def rotor_speeds_squared(p: QuadrotorParams, u1, u2, u3, u4):
    """Invert the corrected mixer (eq 7): the squared rotor speeds that produce (u1, u2, u3, u4).

    u1 = Kp (w1^2 + w2^2 + w3^2 + w4^2), u2 = Kp (w3^2 - w1^2), u3 = Kp (w4^2 - w2^2),
    u4 = Cd (w1^2 - w2^2 + w3^2 - w4^2). Values may be negative (or beyond rotor_speed_max^2) when the
    command is infeasible: the plant clips them, and quad_attitude_ctrl.allocation keeps a command within
    the rotors' limits before it is sent."""
    total = u1 / p.thrust_factor  # sum of w_i^2
    yaw = u4 / p.drag_torque_factor  # (w1^2 + w3^2) - (w2^2 + w4^2)
    odd = 0.5 * (total + yaw)  # w1^2 + w3^2
    even = 0.5 * (total - yaw)  # w2^2 + w4^2
    roll = u2 / p.thrust_factor  # w3^2 - w1^2
    pitch = u3 / p.thrust_factor  # w4^2 - w2^2
    w1_sq = 0.5 * (odd - roll)
    w3_sq = 0.5 * (odd + roll)
    w2_sq = 0.5 * (even - pitch)
    w4_sq = 0.5 * (even + pitch)
    return w1_sq, w2_sq, w3_sq, w4_sq


def mix(p: QuadrotorParams, w1_sq, w2_sq, w3_sq, w4_sq):
    """The corrected mixer (eq 7): (u1, u2, u3, u4) from squared rotor speeds."""
    u1 = p.thrust_factor * (w1_sq + w2_sq + w3_sq + w4_sq)
    u2 = p.thrust_factor * (w3_sq - w1_sq)
    u3 = p.thrust_factor * (w4_sq - w2_sq)
    u4 = p.drag_torque_factor * (w1_sq - w2_sq + w3_sq - w4_sq)
    return u1, u2, u3, u4


def rotor_relative_speed(ops, w1_sq, w2_sq, w3_sq, w4_sq):
    """Omega_r = -w1 + w2 - w3 + w4 from squared speeds (each clipped at zero first).

    The net rotor spin about body +z. The mixer makes u4 = Cd (w1^2 - w2^2 + w3^2 - w4^2), so rotors 1
    and 3 (whose drag torque pushes the body about +z) spin about -z. With that spin, the gyroscopic
    moment -omega x (Jr Omega_r e3) gives exactly the printed signs b6 = -Jr Omega_r / Ix and
    b9 = +Jr Omega_r / Iy; the opposite sum would flip the physics (docs/paper-notes.md, M7)."""
    return (
        ops.sqrt(ops.maximum(w2_sq, 0.0))
        + ops.sqrt(ops.maximum(w4_sq, 0.0))
        - ops.sqrt(ops.maximum(w1_sq, 0.0))
        - ops.sqrt(ops.maximum(w3_sq, 0.0))
    )


def commanded_rotor_relative_speed(p: QuadrotorParams, u1, u2, u3, u4, ops):
    """Omega_r that a command (u1..u4) asks of the rotors, through the nominal mixer inverse: how the
    controllers and the observer estimate the gyroscopic terms without measuring rotor speeds."""
    return rotor_relative_speed(ops, *rotor_speeds_squared(p, u1, u2, u3, u4))


def rotor_inputs(p: QuadrotorParams, ops, w1, w2, w3, w4):
    """What rotors spinning at w1..w4 [rad/s] apply: ((u1, u2, u3, u4) by the mixer, eq 7, and Omega_r).
    The plant applies its rotor speeds through this; the observer reads the applied torques from the
    plant's rotor telemetry through it (with its own nominal model)."""
    w_sq = (w1 * w1, w2 * w2, w3 * w3, w4 * w4)
    return mix(p, *w_sq), rotor_relative_speed(ops, *w_sq)

