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
"""

from __future__ import annotations

from dataclasses import dataclass

from quad_common.mathops import SCALAR


@dataclass(frozen=True)
class MappingLimits:
    vz_min: float = -0.8 * 9.81  # [m/s^2], must exceed -g
    vz_max: float = 2.0 * 9.81  # [m/s^2]
    max_tilt: float = 0.6  # [rad]


def thrust_and_attitude(mass, gravity, vx, vy, vz, psi_d, limits: MappingLimits, ops=SCALAR):
    """Return (u1, phi_d, theta_d, vx_applied, vy_applied, vz_applied)."""
    vz = ops.clip(vz, limits.vz_min, limits.vz_max)
    vertical = vz + gravity
    horizontal = ops.hypot(vx, vy)
    allowed = vertical * ops.tan(limits.max_tilt)
    # scale = min(1, allowed / horizontal), written so that horizontal = 0 gives 1 without dividing by 0.
    scale = allowed / ops.maximum(horizontal, allowed)
    vx = vx * scale
    vy = vy * scale
    u1 = mass * ops.sqrt(vx * vx + vy * vy + vertical * vertical)
    c, s = ops.cos(psi_d), ops.sin(psi_d)
    theta_d = ops.atan((c * vx + s * vy) / vertical)
    phi_d = ops.atan(ops.cos(theta_d) * (s * vx - c * vy) / vertical)
    return u1, phi_d, theta_d, vx, vy, vz
