"""Can the vehicle fly a trajectory? The feed-forward demand of the reference against the limits of the
attitude controller's mapping (eqs 9-11), the rotors and the plant's failure bounds.

A reference with acceleration a_d = (x_d'', y_d'', z_d'') needs, with no error and no disturbance, the
thrust direction of a_d + g e_3 (eq 8), so

* a vertical command z_d'' inside the mapping's clip [vz_min, vz_max] (outside, Vz is clipped and the
  vehicle cannot follow z_d even with perfect feedback);
* a tilt atan(|(x_d'', y_d'')| / (z_d'' + g)) within the mapping's tilt limit ``max_tilt`` (beyond it the
  horizontal demand is scaled down: the vehicle falls behind);
* a thrust m |a_d + g e_3| (true mass) within what the rotors give at their speed limit, 4 K_p w_max^2;
* positions, speed |v_d| and yaw rate |psi_d'| inside the plant's failure limits (``limits.*``): a
  reference beyond them ends the run even when tracked perfectly.

The check samples the reference at every inner tick of the run, exactly the times the cascade evaluates
it, so nothing between samples is missed that the controllers would see. It is a necessary condition,
not a sufficient one: feedback needs room on top of the feed-forward (a trajectory at 95 % of the tilt
limit passes and may still be flown poorly), and disturbances add to the demand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quad_reference.axes import Trajectory


@dataclass(frozen=True)
class Envelope:
    """What the vehicle can do (from the attitude controller's mapping, the model and the plant)."""

    gravity: float
    max_tilt_rad: float  # attitude_controller mapping.max_tilt
    vz_min: float  # attitude_controller mapping.vz_min
    vz_max: float
    true_mass: float  # model.mass x plant uncertainty.mass_scale
    max_thrust_n: float  # 4 K_p w_max^2
    max_abs_position_m: float  # plant limits.*
    max_speed_m_s: float
    max_rate_rad_s: float


def first_violation(trajectory: Trajectory, times: np.ndarray, envelope: Envelope) -> str | None:
    """The first limit (in the order of the module docstring) the reference needs beyond, with the worst
    demand and its time, or None."""
    times = np.asarray(times, dtype=float)
    s = trajectory.evaluate(times)
    e = envelope
    horizontal = np.hypot(s.x_ddot, s.y_ddot)
    vertical = s.z_ddot + e.gravity
    tilt = np.arctan2(horizontal, vertical)  # vertical > 0 wherever the Vz check passes
    thrust = e.true_mass * np.sqrt(horizontal * horizontal + vertical * vertical)
    speed = np.sqrt(s.x_dot * s.x_dot + s.y_dot * s.y_dot + s.z_dot * s.z_dot)
    position = np.maximum(np.maximum(np.abs(s.x), np.abs(s.y)), np.abs(s.z))
    # (how far beyond the limit, at every time; > 0 is a violation), what it means at the worst time
    checks = (
        (np.where(np.isfinite(np.stack(s)).all(axis=0), -1.0, 1.0), lambda i: "is not finite"),
        (e.vz_min - s.z_ddot, lambda i: f"needs z_d'' = {s.z_ddot[i]:.4g} m/s^2, below attitude_controller "
         f"mapping.vz_min = {e.vz_min:g}"),
        (s.z_ddot - e.vz_max, lambda i: f"needs z_d'' = {s.z_ddot[i]:.4g} m/s^2, above attitude_controller "
         f"mapping.vz_max = {e.vz_max:g}"),
        (tilt - e.max_tilt_rad, lambda i: f"needs {tilt[i]:.4g} rad of tilt (x_d'' = {s.x_ddot[i]:.4g}, "
         f"y_d'' = {s.y_ddot[i]:.4g}, z_d'' = {s.z_ddot[i]:.4g} m/s^2), beyond attitude_controller "
         f"mapping.max_tilt = {e.max_tilt_rad:g} rad"),
        (thrust - e.max_thrust_n, lambda i: f"needs {thrust[i]:.4g} N of thrust, beyond the rotors' "
         f"{e.max_thrust_n:.4g} N (4 K_p rotor_speed_max^2)"),
        (position - e.max_abs_position_m, lambda i: f"reaches {position[i]:.4g} m from the origin on an axis, "
         f"beyond plant limits.max_abs_position_m = {e.max_abs_position_m:g}"),
        (speed - e.max_speed_m_s, lambda i: f"needs a speed of {speed[i]:.4g} m/s, beyond plant "
         f"limits.max_speed_m_s = {e.max_speed_m_s:g}"),
        (np.abs(s.psi_dot) - e.max_rate_rad_s, lambda i: f"needs |psi_d'| = {abs(s.psi_dot[i]):.4g} rad/s, "
         f"beyond plant limits.max_rate_rad_s = {e.max_rate_rad_s:g}"),
    )
    for excess, describe in checks:
        excess = np.where(np.isnan(excess), np.inf, excess)
        if np.any(excess > 0.0):
            i = int(np.argmax(excess))  # the worst time
            return (f"{describe(i)} at t = {times[i]:.4g} s (the worst of {np.count_nonzero(excess > 0.0)} "
                    "ticks beyond it): the vehicle cannot fly this trajectory")
    return None


def tick_times(duration_s: float, inner_rate_hz: float) -> np.ndarray:
    """Every inner tick time of a run, t_k = k / rate for k = 0 .. N (the times the reference is used)."""
    ticks = int(round(duration_s * inner_rate_hz))
    return np.arange(ticks + 1) / inner_rate_hz

