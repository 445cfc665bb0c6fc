"""Run metrics, computed the same way for the in-process simulator and for a recorded graph run.

Input is a *signal log*: a mapping of names to equal-length 1-D NumPy arrays (see ``SIGNALS``), built
either by the simulator or from a bag. Errors are measured against the reference the controllers were
given (the prefiltered x_d, y_d; z_d; psi_d) and, for roll and pitch, against the filtered desired angles
of the inner loop. Values after the settling window (``settle_s``) say how well a scheme tracks once the
initial transient is over; settling time says how long that transient took.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

STATE_SIGNALS = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
REFERENCE_SIGNALS = ("x_d", "y_d", "z_d", "psi_d", "x_d_dot", "y_d_dot", "z_d_dot", "psi_d_dot",
                     "x_d_ddot", "y_d_ddot", "z_d_ddot", "psi_d_ddot")
SETPOINT_SIGNALS = ("phi_d", "theta_d")
COMMAND_SIGNALS = ("vx_cmd", "vy_cmd", "vz_cmd", "u1", "u2", "u3", "u4")
ESTIMATE_SIGNALS = ("d_hat_phi", "d_hat_theta", "d_hat_psi")
DISTURBANCE_SIGNALS = ("d_x", "d_y", "d_z", "d_phi", "d_theta", "d_psi")
# The rotor speeds at the end of the tick's interval [t_k, t_k+1] (/quad/rotor_speeds stamped t_k+1; without
# motor lag the speeds held over the interval) [rad/s].
ROTOR_SIGNALS = ("w1", "w2", "w3", "w4")
SIGNALS = ("t",) + STATE_SIGNALS + REFERENCE_SIGNALS + SETPOINT_SIGNALS + COMMAND_SIGNALS + ESTIMATE_SIGNALS \
    + DISTURBANCE_SIGNALS + ROTOR_SIGNALS

# Tracked axis -> (actual signal, desired signal).
TRACKED_AXES = {
    "x": ("x", "x_d"),
    "y": ("y", "y_d"),
    "z": ("z", "z_d"),
    "phi": ("phi", "phi_d"),
    "theta": ("theta", "theta_d"),
    "psi": ("psi", "psi_d"),
}
# Settling tolerance per axis: 2 cm for positions, 0.02 rad for angles.
DEFAULT_TOLERANCE = {"x": 0.02, "y": 0.02, "z": 0.02, "phi": 0.02, "theta": 0.02, "psi": 0.02}


def tracking_error(log: Mapping[str, np.ndarray], axis: str) -> np.ndarray:
    actual, desired = TRACKED_AXES[axis]
    e = np.asarray(log[actual]) - np.asarray(log[desired])
    if axis == "psi":
        e = np.remainder(e + np.pi, 2.0 * np.pi) - np.pi
    return e


def settling_time(t: np.ndarray, error: np.ndarray, tolerance: float) -> float:
    """Time after which |error| stays within ``tolerance`` to the end (nan if it never settles)."""
    outside = np.nonzero(np.abs(error) > tolerance)[0]
    if outside.size == 0:
        return float(t[0]) if t.size else math.nan
    last = outside[-1]
    return float(t[last + 1]) if last + 1 < t.size else math.nan


def _integral(t: np.ndarray, y: np.ndarray) -> float:
    return float(np.trapezoid(y, t)) if t.size > 1 else 0.0


def compute_metrics(log: Mapping[str, np.ndarray], settle_s: float = 2.0,
                    tolerance: Mapping[str, float] = DEFAULT_TOLERANCE) -> dict:
    """Per-axis RMSE, IAE and max error after the settling window, settling time, control effort,
    chattering (mean absolute change of each input per second) and the observer's estimation error."""
    t = np.asarray(log["t"])
    after = t >= settle_s
    t_after = t[after]
    axes = {}
    for axis in TRACKED_AXES:
        e = tracking_error(log, axis)
        ea = e[after]
        axes[axis] = {
            "rmse": float(np.sqrt(np.mean(ea**2))) if ea.size else math.nan,
            "iae": _integral(t_after, np.abs(ea)),
            "max_abs": float(np.max(np.abs(ea))) if ea.size else math.nan,
            "settling_time_s": settling_time(t, e, tolerance[axis]),
        }
    duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    effort = {}
    for u in ("u1", "u2", "u3", "u4"):
        values = np.asarray(log[u])
        effort[u] = {
            "rms": float(np.sqrt(np.mean(values**2))) if values.size else math.nan,
            "max_abs": float(np.max(np.abs(values))) if values.size else math.nan,
            # Total variation per second: large for a chattering input, small for a smooth one.
            "chattering": float(np.sum(np.abs(np.diff(values))) / duration) if duration > 0 else math.nan,
        }
    observer = {}
    for axis in ("phi", "theta", "psi"):
        err = (np.asarray(log[f"d_hat_{axis}"]) - np.asarray(log[f"d_{axis}"]))[after]
        observer[axis] = {
            "rmse": float(np.sqrt(np.mean(err**2))) if err.size else math.nan,
            "max_abs": float(np.max(np.abs(err))) if err.size else math.nan,
        }
    return {"settle_window_s": settle_s, "duration_s": duration, "samples": int(t.size),
            "tracking": axes, "control": effort, "observer": observer}


def metrics_table(metrics: Mapping) -> str:
    """A plain-text table of the tracking metrics, for the terminal."""
    lines = [f"{'axis':<6} {'RMSE':>10} {'IAE':>10} {'max|e|':>10} {'settle[s]':>10}"]
    for axis, m in metrics["tracking"].items():
        lines.append(f"{axis:<6} {m['rmse']:10.4g} {m['iae']:10.4g} {m['max_abs']:10.4g} "
                     f"{m['settling_time_s']:10.3g}")
    lines.append(f"{'input':<6} {'RMS':>10} {'max|u|':>10} {'chatter/s':>10}")
    for name, m in metrics["control"].items():
        lines.append(f"{name:<6} {m['rms']:10.4g} {m['max_abs']:10.4g} {m['chattering']:10.4g}")
    lines.append(f"{'FDO':<6} {'RMSE':>10} {'max|e|':>10}")
    for axis, m in metrics["observer"].items():
        lines.append(f"{axis:<6} {m['rmse']:10.4g} {m['max_abs']:10.4g}")
    return "\n".join(lines)
