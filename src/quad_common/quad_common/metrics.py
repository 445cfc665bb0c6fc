"""Run metrics, computed the same way for the in-process simulator and for a recorded graph run.

Input is a *signal log*: a mapping of names to equal-length 1-D NumPy arrays (see ``SIGNALS``), built
either by the simulator or from a bag. Errors are measured against the reference the controllers were
given (the prefiltered x_d, y_d; z_d; psi_d) and, for roll and pitch, against the filtered desired angles
of the inner loop. Values after the settling window (``settle_s``) say how well a scheme tracks once the
initial transient is over; settling time says how long that transient took.

The tracking verdict (:func:`tracking_exceeded`, :func:`tracking_verdict`): a run that ran to its end
but whose error on some axis left its bound (``graph.tracking.*``) after the settling window did not
track; its status becomes ``tracking_lost`` (:func:`tracked_status`), naming the axis and the time. The
graph run, the in-process run, the Monte Carlo batch, ``quad compare`` and the robustness study all
judge with these functions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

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


COMPLETED = "completed"
TRACKING_LOST = "tracking_lost"
FLOWN = (COMPLETED, TRACKING_LOST)  # the statuses of a run that reached its end
# A rotor whose speed is within this fraction of w_max of a limit (0 or w_max) runs at that limit.
ROTOR_LIMIT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class TrackingBounds:
    """``graph.tracking.*``: the settling window and the largest |error| per tracked axis after it (in
    TRACKED_AXES order: x, y, z [m], phi, theta, psi [rad])."""

    settle_s: float = 2.0
    max_error: tuple[float, ...] = (0.25, 0.25, 0.25, 0.3, 0.3, 0.3)

    def __post_init__(self):
        values = tuple(float(v) for v in self.max_error)
        if len(values) != len(TRACKED_AXES) or not all(v > 0.0 for v in values):
            raise ValueError(f"max_error needs {len(TRACKED_AXES)} bounds > 0 ({', '.join(TRACKED_AXES)}), "
                             f"got {self.max_error!r}")
        if not (math.isfinite(self.settle_s) and self.settle_s >= 0.0):
            raise ValueError(f"settle_s must be a finite time >= 0, got {self.settle_s!r}")
        object.__setattr__(self, "max_error", values)

    @classmethod
    def from_params(cls, values) -> TrackingBounds:
        return cls(values["graph.tracking.settle_s"], tuple(values["graph.tracking.max_position_error_m"])
                   + tuple(values["graph.tracking.max_attitude_error_rad"]))


def tracking_exceeded(t, errors, bounds: TrackingBounds):
    """Per axis (TRACKED_AXES order), whether |error| is beyond its bound at time(s) ``t`` after the
    settling window: ``errors`` is a sequence of 6 arrays (any shape broadcasting with ``t``). The one
    rule every verdict uses (the batch applies it tick by tick)."""
    after = np.asarray(t) >= bounds.settle_s
    return [after & (np.abs(e) > bound) for e, bound in zip(errors, bounds.max_error)]


def tracking_verdict(log: Mapping[str, np.ndarray], bounds: TrackingBounds) -> dict | None:
    """None, or where tracking was first lost: ``{"axis", "time_s", "error", "bound"}`` (the earliest
    tick on any axis; a tie goes to the first axis of TRACKED_AXES)."""
    t = np.asarray(log["t"])
    errors = [tracking_error(log, axis) for axis in TRACKED_AXES]
    first = None
    for axis, e, bad, bound in zip(TRACKED_AXES, errors, tracking_exceeded(t, errors, bounds), bounds.max_error):
        hits = np.flatnonzero(bad)
        if hits.size and (first is None or hits[0] < first[1]):
            first = (axis, int(hits[0]), float(e[hits[0]]), bound)
    if first is None:
        return None
    axis, k, error, bound = first
    return {"axis": axis, "time_s": float(t[k]), "error": error, "bound": bound}


def describe_verdict(verdict: Mapping) -> str:
    unit = "m" if verdict["axis"] in ("x", "y", "z") else "rad"
    return (f"{verdict['axis']} error {verdict['error']:.3g} {unit} beyond its bound {verdict['bound']:g} {unit} "
            f"at t = {verdict['time_s']:.3f} s")


def tracked_status(status: str, verdict: Mapping | None) -> tuple[str, str]:
    """(status, detail): ``completed`` becomes ``tracking_lost`` when the verdict found a lost axis; any
    other end (a limit, a fault) keeps its status."""
    if status == COMPLETED and verdict is not None:
        return TRACKING_LOST, describe_verdict(verdict)
    return status, ""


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


def rotor_saturation(log: Mapping[str, np.ndarray], rotor_speed_max: float) -> dict:
    """Per rotor (w1..w4, the speeds at the end of each tick's interval) and for any rotor: the ticks
    during which it ran at a limit (within ROTOR_LIMIT_TOLERANCE x w_max of 0 or w_max), the time that is
    (ticks x the tick period) and its largest speed. A log without rotor telemetry (NaN) counts none."""
    t = np.asarray(log["t"])
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    tol = ROTOR_LIMIT_TOLERANCE * rotor_speed_max
    at_limit = []
    out = {}
    for i, name in enumerate(ROTOR_SIGNALS, start=1):
        w = np.asarray(log[name])
        limited = (w <= tol) | (w >= rotor_speed_max - tol)
        at_limit.append(limited)
        n = int(np.count_nonzero(limited))
        out[f"rotor_{i}"] = {"saturated_ticks": n, "time_s": n * dt,
                             "max_speed": float(np.max(w)) if w.size and not np.all(np.isnan(w)) else math.nan}
    n = int(np.count_nonzero(np.logical_or.reduce(at_limit))) if at_limit and t.size else 0
    out["any"] = {"saturated_ticks": n, "time_s": n * dt}
    return out


def compute_metrics(log: Mapping[str, np.ndarray], settle_s: float = 2.0,
                    tolerance: Mapping[str, float] = DEFAULT_TOLERANCE, rotor_speed_max: float | None = None) -> dict:
    """Per-axis RMSE, IAE and max error after the settling window, settling time, control effort,
    chattering (mean absolute change of each input per second), the observer's estimation error and,
    given ``rotor_speed_max``, the rotors' time at their limits (:func:`rotor_saturation`)."""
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
    out = {"settle_window_s": settle_s, "duration_s": duration, "samples": int(t.size),
           "tracking": axes, "control": effort, "observer": observer}
    if rotor_speed_max is not None:
        out["rotors"] = rotor_saturation(log, rotor_speed_max)
    return out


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
    if "rotors" in metrics:
        lines.append(f"{'rotor':<6} {'at limit':>10} {'time[s]':>10} {'max w':>10}")
        for name, m in metrics["rotors"].items():
            lines.append(f"{name.removeprefix('rotor_'):<6} {m['saturated_ticks']:10d} {m['time_s']:10.4g} "
                         f"{m.get('max_speed', math.nan):10.4g}")
    return "\n".join(lines)
