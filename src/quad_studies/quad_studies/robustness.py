"""The robustness study's pieces (scripts/study_robustness.py writes docs/robustness.md with them).

Two kinds of batch, both on :func:`quad_studies.batch.simulate_batch` (NumPy array backend), one batch
per scheme (:data:`quad_bringup.graph_config.SCHEMES`) with the same members, so schemes are compared on
identical draws:

* a Monte Carlo batch over every uncertainty at once (:data:`MONTE_CARLO`), summarised by
  :func:`error_statistics`: success rate with failure reasons, and median / p90 / p95 / max of the
  per-member RMSE of each axis over the members that reached the end (tracked or not);
* one-factor sweeps (:data:`SWEEPS`): one quantity stepped over a grid, everything else as in the
  scenario, each level one member of a single batch (:func:`sweep_draws`); sensor noise, which
  :class:`quad_studies.batch.BatchSpec` sets per batch, is swept with one batch per level
  (:func:`noise_spec`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from quad_studies.batch import AXES, BatchResult, BatchSpec, MemberDraws, draw_members

# Sensor noise of the Monte Carlo batch: standard deviations per sample at 500 Hz, white, unfiltered, of
# the order of a motion-capture position fix (2 mm, 5 mm/s) and a MEMS IMU with its attitude estimator
# (1 mrad; gyro 2 mrad/s, about 0.006 deg/s/sqrt(Hz) over 250 Hz). The noise sweep scales all four together.
NOISE_POSITION_M = 0.002
NOISE_VELOCITY_M_S = 0.005
NOISE_ANGLE_RAD = 0.001
NOISE_RATE_RAD_S = 0.002

# Everything at once: disturbance amplitude x [0.5, 1.5] and frequency [0.4, 1.6] rad/s per axis with
# random phase (the paper's 2 sin(0.8 t) is the middle), mass and inertia mismatch +-30 %, initial
# offsets of up to 10 cm and 0.05 rad per axis, and the sensor noise above.
MONTE_CARLO = BatchSpec(
    disturbance_amplitude_scale=(0.5, 1.5), disturbance_frequency_rad_s=(0.4, 1.6), random_phase=True,
    mass_scale=(0.7, 1.3), inertia_scale=(0.7, 1.3),
    initial_position_offset_m=(-0.1, 0.1), initial_attitude_offset_rad=(-0.05, 0.05),
    noise_position_m=NOISE_POSITION_M, noise_velocity_m_s=NOISE_VELOCITY_M_S, noise_angle_rad=NOISE_ANGLE_RAD,
    noise_rate_rad_s=NOISE_RATE_RAD_S)

# One-factor sweeps: name -> (label, levels). Mass and inertia go beyond +-30 % to find where a scheme
# breaks; "disturbance_amplitude" scales all six amplitudes, "disturbance_frequency" sets all six
# frequencies [rad/s]; "noise" multiplies the Monte Carlo sensor noise.
SWEEPS: dict[str, tuple[str, tuple[float, ...]]] = {
    "mass": ("true mass / nominal", tuple(round(0.5 + 0.1 * i, 10) for i in range(11))),
    "inertia": ("true inertia / nominal (Ix, Iy, Iz)", tuple(round(0.5 + 0.1 * i, 10) for i in range(11))),
    "disturbance_amplitude": ("disturbance amplitude / 2", (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)),
    "disturbance_frequency": ("disturbance frequency [rad/s]", (0.2, 0.4, 0.8, 1.2, 1.6, 2.0, 3.0, 4.0, 6.0, 8.0)),
    "noise": ("sensor noise / Monte Carlo noise", (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)),
}
PERCENTILES = (50, 90, 95)


@dataclass(frozen=True)
class AxisStatistics:
    median: float
    p90: float
    p95: float
    max: float


def error_statistics(result: BatchResult) -> dict:
    """Success rate, failures per reason and, per axis, median / p90 / p95 / max of the per-member RMSE
    over the members that reached the end, tracked or not (NaN when none did). The success rate counts
    the members that completed and tracked (quad_common.metrics' verdict)."""
    ok = result.flown
    axes = {}
    for axis in AXES:
        values = result.rmse[axis][ok]
        if values.size:
            median, p90, p95 = (float(v) for v in np.percentile(values, PERCENTILES))
            axes[axis] = AxisStatistics(median, p90, p95, float(np.max(values)))
        else:
            axes[axis] = AxisStatistics(math.nan, math.nan, math.nan, math.nan)
    return {"size": result.size, "completed": result.n_completed, "flown": result.n_flown,
            "success_rate": result.success_rate,
            "failures": dict(sorted(result.failure_counts().items())), "rmse": axes}


def sweep_draws(config, factor: str, levels: Sequence[float]) -> MemberDraws:
    """One member per level: the scenario as configured, with only ``factor`` changed (see SWEEPS)."""
    if factor not in SWEEPS or factor == "noise":
        raise ValueError(f"unknown sweep factor {factor!r} (member sweeps: "
                         f"{', '.join(f for f in SWEEPS if f != 'noise')}; noise: noise_spec)")
    levels = np.asarray(levels, dtype=float)
    if levels.ndim != 1 or levels.size == 0 or not np.all(np.isfinite(levels)):
        raise ValueError(f"levels must be a non-empty list of finite numbers, got {levels!r}")
    base = draw_members(config, BatchSpec(), levels.size, seed=0)  # no randomisation: the scenario
    if factor in ("mass", "inertia"):
        if np.any(levels <= 0.0):
            raise ValueError(f"{factor} scales must be > 0, got {levels!r}")
        name = f"{factor}_scale"
        return dataclasses.replace(base, **{name: getattr(base, name) * levels})
    if np.any(levels < 0.0):
        raise ValueError(f"{factor} levels must be >= 0, got {levels!r}")
    if factor == "disturbance_amplitude":
        return dataclasses.replace(base, amplitude=base.amplitude * levels[None, :])
    return dataclasses.replace(base, frequency_rad_s=np.broadcast_to(levels, base.frequency_rad_s.shape).copy())


def noise_spec(multiplier: float) -> BatchSpec:
    """The scenario with the Monte Carlo sensor noise scaled by ``multiplier`` and nothing else drawn."""
    return BatchSpec(noise_position_m=NOISE_POSITION_M * multiplier, noise_velocity_m_s=NOISE_VELOCITY_M_S * multiplier,
                     noise_angle_rad=NOISE_ANGLE_RAD * multiplier, noise_rate_rad_s=NOISE_RATE_RAD_S * multiplier)
