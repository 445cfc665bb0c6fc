"""From virtual accelerations (Vx, Vy, Vz) to thrust and desired angles: eqs (9)-(11), with limits.

    u1      = m sqrt(Vx^2 + Vy^2 + (Vz + g)^2)                                   (9)
    theta_d = atan((cos psi_d Vx + sin psi_d Vy) / (Vz + g))                     (11)
    phi_d   = atan(cos theta_d (sin psi_d Vx - cos psi_d Vy) / (Vz + g))         (10)

Eq (10) inverts eq (8) only with the corrected sign of Vy (see quad_common.model).

Saturation (not in the paper, which feeds raw steps and diverges): Vz is clipped to
[vz_min, vz_max] with vz_min > -g, so Vz + g stays positive and the atan branches never flip; then the
horizontal demand is scaled down so that the tilt, acos(cos phi_d cos theta_d) = atan(|Vxy| / (Vz + g)),
never exceeds ``max_tilt``. Scaling the horizontal part keeps the vertical thrust component m (Vz + g)
exactly, so the altitude loop is not disturbed when the tilt limit is active (clipping phi_d and theta_d
separately without recomputing u1 made the altitude run away in a sweep).

Tilt reference (``tilt_reference``, not in the paper; docs/paper-notes.md T15). ``vertical`` is eqs (10)-(11)
as printed: the tilt is atan(|Vxy| / (Vz + g)). Vz is the altitude law's output, which includes what that
law learned to hold the vehicle up: a vehicle 30 % lighter than the nominal ``mass`` hovers at
Vz + g = 0.7 g, so the same Vx asks for 1/0.7 = 1.43 times the tilt, and the horizontal loop's gain is
m / m_true whatever the altitude law does. ``gravity`` (the default) takes the tilt against g instead,
atan(|Vxy| / g), and keeps the vertical thrust m (Vz + g): the horizontal thrust is then
m (Vx, Vy) (Vz + g) / g, and since the altitude law makes the true vertical specific force about g
(u1 cos(tilt) / m_true = g on average), the horizontal acceleration the vehicle gets is (Vx, Vy) whatever
the true mass. This is PX4's position controller with MPC_ACC_DECOUPLE = 1 (its default): the attitude
from the acceleration set-point with g, the thrust scaled so that its vertical part is what the vertical
loop asked for. The tilt limit applies to atan(|Vxy| / reference) in both readings.

Low-thrust tilt (``max_tilt_low_thrust``, not in the paper; docs/paper-notes.md T16). At a given tilt the
horizontal acceleration the vehicle gets is (Vz + g) tan(tilt): when the vertical loop asks for less than
g (an upward disturbance, a descent), the limit ``max_tilt`` leaves less than the g tan(max_tilt) the
horizontal loop has at hover (4.2 instead of 6.7 m/s^2 at Vz + g = 0.63 g). With ``max_tilt_low_thrust``
above ``max_tilt`` the tilt may then rise, up to that bound, as far as keeps the hover budget
g tan(max_tilt) available: tan(limit) = min(max(tan(max_tilt), g tan(max_tilt) / (Vz + g)),
tan(max_tilt_low_thrust)). Nothing changes where Vz + g >= g; ``max_tilt_low_thrust`` = 0 (the default) keeps
the tilt limit of a fixed angle, bit for bit. The vertical thrust stays m (Vz + g) either way: altitude
keeps its priority, the horizontal loop gets the acceleration the thrust allows within the bound (this
vehicle's rotors give 25 times the hover thrust, so the bound, not the rotors, is what limits it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quad_common.mathops import SCALAR

# What the tilt of eqs (10)-(11) is taken against: the commanded vertical specific force Vz + g (as printed)
# or g (decoupled from the altitude law's output; module docstring).
TILT_REFERENCES = ("vertical", "gravity")


@dataclass(frozen=True)
class MappingLimits:
    vz_min: float = -0.8 * 9.81  # [m/s^2], must exceed -g
    vz_max: float = 2.0 * 9.81  # [m/s^2]
    max_tilt: float = 0.6  # [rad]
    tilt_reference: str = "gravity"  # one of TILT_REFERENCES
    max_tilt_low_thrust: float = 0.0  # [rad], 0 (off) or >= max_tilt: the bound the limit may rise to when Vz + g < g

    def __post_init__(self):
        if self.tilt_reference not in TILT_REFERENCES:
            raise ValueError(f"tilt_reference must be one of {', '.join(TILT_REFERENCES)}, got {self.tilt_reference!r}")
        if self.max_tilt_low_thrust != 0.0 and not self.max_tilt <= self.max_tilt_low_thrust < 0.5 * math.pi:
            raise ValueError(f"max_tilt_low_thrust must be 0 (off) or lie in [max_tilt, pi/2), got "
                             f"{self.max_tilt_low_thrust!r} (max_tilt {self.max_tilt!r})")


def tilt_limit_tangent(vertical, gravity, limits: MappingLimits, ops=SCALAR):
    """tan of the tilt limit at the vertical specific force ``vertical`` = Vz + g (module docstring)."""
    tangent = ops.tan(limits.max_tilt)
    if limits.max_tilt_low_thrust <= limits.max_tilt:  # 0: off
        return tangent
    return ops.minimum(ops.maximum(tangent, gravity * tangent / vertical), ops.tan(limits.max_tilt_low_thrust))


def thrust_and_attitude(mass, gravity, vx, vy, vz, psi_d, limits: MappingLimits, ops=SCALAR):
    """Return (u1, phi_d, theta_d, vx_applied, vy_applied, vz_applied). The applied values are in the
    units of the command (what the outer laws asked for, after the Vz clip and the tilt limit)."""
    vz = ops.clip(vz, limits.vz_min, limits.vz_max)
    vertical = vz + gravity
    reference = vertical if limits.tilt_reference == "vertical" else gravity
    horizontal = ops.hypot(vx, vy)
    allowed = reference * tilt_limit_tangent(vertical, gravity, limits, ops)
    # scale = min(1, allowed / horizontal), written so that horizontal = 0 gives 1 without dividing by 0.
    scale = allowed / ops.maximum(horizontal, allowed)
    vx = vx * scale
    vy = vy * scale
    c, s = ops.cos(psi_d), ops.sin(psi_d)
    if limits.tilt_reference == "vertical":  # eqs (9)-(11) as printed
        u1 = mass * ops.sqrt(vx * vx + vy * vy + vertical * vertical)
        theta_d = ops.atan((c * vx + s * vy) / vertical)
        phi_d = ops.atan(ops.cos(theta_d) * (s * vx - c * vy) / vertical)
        return u1, phi_d, theta_d, vx, vy, vz
    # gravity: the same angles with g for Vz + g; u1 = m (Vz + g) / cos(tilt), the horizontal thrust
    # m (Vx, Vy) (Vz + g) / g.
    theta_d = ops.atan((c * vx + s * vy) / gravity)
    phi_d = ops.atan(ops.cos(theta_d) * (s * vx - c * vy) / gravity)
    stretch = vertical / gravity
    hx, hy = vx * stretch, vy * stretch
    u1 = mass * ops.sqrt(hx * hx + hy * hy + vertical * vertical)
    return u1, phi_d, theta_d, vx, vy, vz
