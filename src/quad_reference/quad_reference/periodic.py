"""Closed periodic paths made of one sinusoid per axis: a circle (``trajectory.type: circle``) and a
Lissajous curve (``trajectory.type: lissajous``, the figure-8 among them). Exact derivatives of every
order: each axis is offset + A sin(w t + phase) (quad_reference.axes.SinusoidAxis).

Circle (horizontal, at constant height and yaw), angle theta(t) = rate t + phase:

    x = c_x + r cos theta,   y = c_y + r sin theta,   z = c_z,   psi = yaw

Lissajous, base frequency w and a frequency ratio per axis:

    a_d = c_a + A_a sin(n_a w t + phase_a)   for a in (x, y, z, psi)

With whole-number ratios the curve closes after 2 pi / w; the figure-8 is n = (1, 2) on (x, y) with zero
phases, which passes through its centre at t = 0.

Both start at full speed (like the paper's z_d = sin t): at t = 0 the reference moves while the vehicle
is at rest, so the first second is a transient. Put the start point where the vehicle is (the circle's
``phase`` and ``center``, the Lissajous phases): a start 1 m away is a 1 m step, which the cascade flies
only through its tilt limit.
"""

from __future__ import annotations

import math

from quad_reference.axes import AxesTrajectory, SinusoidAxis


def _triple(name: str, values, length: int) -> tuple[float, ...]:
    values = tuple(float(v) for v in values)
    if len(values) != length or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be {length} finite numbers, got {values!r}")
    return values


class Circle(AxesTrajectory):
    def __init__(self, center=(0.0, 0.0, 0.0), radius_m: float = 1.0, angular_rate_rad_s: float = 0.5,
                 phase_rad: float = 0.0, yaw_rad: float = 0.0):
        cx, cy, cz = _triple("center", center, 3)
        if not (math.isfinite(radius_m) and radius_m > 0.0):
            raise ValueError(f"radius_m must be > 0, got {radius_m!r}")
        self.center, self.radius_m, self.angular_rate_rad_s = (cx, cy, cz), float(radius_m), float(angular_rate_rad_s)
        super().__init__(
            SinusoidAxis(cx, radius_m, angular_rate_rad_s, phase_rad + 0.5 * math.pi),  # r cos theta
            SinusoidAxis(cy, radius_m, angular_rate_rad_s, phase_rad),
            SinusoidAxis(cz),
            SinusoidAxis(yaw_rad),
        )


class Lissajous(AxesTrajectory):
    def __init__(self, center=(0.0, 0.0, 0.0, 0.0), amplitude=(1.0, 0.5, 0.0, 0.0),
                 base_frequency_rad_s: float = 0.5, frequency_ratio=(1.0, 2.0, 1.0, 1.0), phase_rad=(0.0,) * 4):
        center, amplitude = _triple("center", center, 4), _triple("amplitude", amplitude, 4)
        ratio, phase = _triple("frequency_ratio", frequency_ratio, 4), _triple("phase_rad", phase_rad, 4)
        if not (math.isfinite(base_frequency_rad_s) and base_frequency_rad_s >= 0.0):
            raise ValueError(f"base_frequency_rad_s must be >= 0, got {base_frequency_rad_s!r}")
        super().__init__(*(SinusoidAxis(c, a, n * base_frequency_rad_s, p)
                           for c, a, n, p in zip(center, amplitude, ratio, phase)))
