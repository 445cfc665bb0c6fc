"""Monte Carlo batch simulation: B randomised runs of one scenario stepped together.

The batch reuses :class:`quad_bringup.simulator.Cascade` with ``ops=ARRAY``: every law, the plant and the
disturbance are the very objects of the single-run path, with each value a NumPy array of shape (B,).
Nothing of the cascade is re-implemented here; this module only

1. draws the members' randomised values (:class:`BatchSpec` -> :class:`MemberDraws`),
2. builds the batch plant from them (true parameters, disturbance, initial state),
3. adds sensor noise to what the controllers measure (``Cascade(noise=...)``: the plant node's model,
   quad_plant.sensor_noise), and
4. steps the cascade, checks the limits every tick, and keeps running sums of the tracking errors so that
   memory stays O(B) whatever the duration (no per-tick log is kept).

Randomisation (all ranges are ``(low, high)``, drawn uniformly; the defaults draw nothing and reproduce
the configured scenario exactly):

* disturbance amplitude: configured ``disturbance.amplitude`` x a scale drawn per axis and member;
* disturbance frequency [rad/s]: drawn per axis and member, replacing the configured one (None: keep);
* disturbance phase: uniform on [0, 2 pi) per axis and member when ``random_phase`` (else configured);
* mass and inertia (Ix, Iy, Iz together): the plant's configured ``uncertainty.*_scale`` x a scale drawn
  per member; the controllers keep the nominal model, so this is parameter mismatch;
* initial state: offsets added to the configured x, y, z (one draw per axis) and phi, theta, psi;
* sensor noise: zero-mean Gaussian, standard deviations per channel group of the odometry (position m,
  body velocity m/s, attitude rad, body rates rad/s), added to the odometry the controllers see at every
  tick by the plant node's model (quad_plant.sensor_noise); the plant state, the limit checks and the
  tracking errors use the true state. With no noise in the spec, the configured ``plant.noise.*`` applies.

Tracking errors are those of :func:`quad_common.metrics.compute_metrics` (x, y, z against the
reference the controllers were given, phi, theta against the filtered desired angles, psi wrapped),
sampled at the ticks t_k >= ``settle_s`` with the true state at t_k, as the single-run log does. RMSE and
max |e| come from running sums over those ticks. The observer error (d_hat - D on phi, theta, psi) is
accumulated the same way.

Tracking: a member that reaches the end but whose error left a bound of ``graph.tracking.*`` after the
settling window ends ``tracking_lost`` (quad_common.metrics.tracking_exceeded, tick by tick; the axis
and time of the first excursion are kept); its error statistics are kept too.

Failures: after every tick the plant state is checked against the configured limits
(:func:`quad_plant.dynamics.check_limits`); a member's first broken limit names its status (one of
:data:`quad_plant.dynamics.LIMIT_STATUSES`; a non-finite command shows as ``non_finite_state`` one tick
later) and the time of the state that broke it (t_{k+1}) is its failure time. A failed member keeps being
stepped with the others (masking it out would cost more than it saves) but its errors are excluded from
every statistic (NaN in the per-member arrays) and it is counted in the failure counts. The arithmetic is
elementwise across members, so a diverged member's inf/NaN never reaches another member; NumPy's
floating-point warnings are silenced for the batch loop (``np.errstate``) because diverged members raise
them by design. The loop stops early once every member has failed.

Reproducibility: ``simulate_batch(config, spec, size, seed)`` is a deterministic function of its
arguments (same NumPy build and machine: identical results, bit for bit). Member m draws its values from
``SeedSequence(seed, spawn_key=(m, 0))``, and its sensor noise is the counter-based noise of (seed, m, tick,
channel) (quad_plant.sensor_noise), so a member's draws do not depend on the batch size or on the other
members: ``simulate_batch(...,
size=1, first_member=m)`` re-runs member m of any batch of the same (config, spec, seed) alone (equal up
to round-off: NumPy may evaluate a few transcendental functions through a different SIMD path for another
array length). Each member always draws every randomised value (fixed layout), so changing one range
does not change another quantity's realisation. An optional gust (``gust.rms``) uses the plant's own
seeded realisations: member m gets gust member m of ``gust.seed``.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import multiprocessing
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from quad_bringup.graph_config import RunConfig
from quad_bringup.simulator import Cascade
from quad_common.mathops import ARRAY, stack_rows
from quad_common.metrics import (
    COMPLETED,
    ROTOR_LIMIT_TOLERANCE,
    ROTOR_SIGNALS,
    SIGNALS,
    TRACKED_AXES,
    TRACKING_LOST,
    TrackingBounds,
    tracking_exceeded,
)
from quad_plant.dynamics import PHI, PSI, THETA, QuadrotorPlant, X, Y, Z, status_name
from quad_plant.params import noise_from_params, plant_from_params
from quad_plant.sensor_noise import SensorNoise

AXES = tuple(TRACKED_AXES)  # x, y, z, phi, theta, psi
OBSERVER_AXES = ("phi", "theta", "psi")

Range = tuple[float, float]


def _check_range(name: str, r, low: float | None = None, low_open: bool = False) -> Range:
    try:
        lo, hi = (float(v) for v in r)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (low, high) pair of numbers, got {r!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise ValueError(f"{name} must be finite with low <= high, got {r!r}")
    if low is not None and (lo <= low if low_open else lo < low):
        raise ValueError(f"{name} must be {'>' if low_open else '>='} {low}, got {r!r}")
    return lo, hi


@dataclass(frozen=True)
class BatchSpec:
    """What to randomise across the members of a batch. Defaults: nothing (the configured scenario)."""

    disturbance_amplitude_scale: Range = (1.0, 1.0)  # x configured amplitude, per axis and member
    disturbance_frequency_rad_s: Range | None = None  # per axis and member; None keeps the configured
    random_phase: bool = False  # phase uniform on [0, 2 pi) per axis and member
    mass_scale: Range = (1.0, 1.0)  # x configured uncertainty.mass_scale, per member
    inertia_scale: Range = (1.0, 1.0)  # x configured uncertainty.inertia_scale (Ix, Iy, Iz), per member
    initial_position_offset_m: Range = (0.0, 0.0)  # added to x, y, z (each drawn)
    initial_attitude_offset_rad: Range = (0.0, 0.0)  # added to phi, theta, psi (each drawn)
    noise_position_m: float = 0.0  # sensor noise std on x, y, z
    noise_velocity_m_s: float = 0.0  # on vx, vy, vz
    noise_angle_rad: float = 0.0  # on phi, theta, psi
    noise_rate_rad_s: float = 0.0  # on phi_dot, theta_dot, psi_dot

    def __post_init__(self):
        _check_range("disturbance_amplitude_scale", self.disturbance_amplitude_scale, low=0.0)
        if self.disturbance_frequency_rad_s is not None:
            _check_range("disturbance_frequency_rad_s", self.disturbance_frequency_rad_s, low=0.0)
        _check_range("mass_scale", self.mass_scale, low=0.0, low_open=True)
        _check_range("inertia_scale", self.inertia_scale, low=0.0, low_open=True)
        _check_range("initial_position_offset_m", self.initial_position_offset_m)
        _check_range("initial_attitude_offset_rad", self.initial_attitude_offset_rad)
        for name in ("noise_position_m", "noise_velocity_m_s", "noise_angle_rad", "noise_rate_rad_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite std >= 0, got {v!r}")

    @classmethod
    def paper_monte_carlo(cls, **changes) -> BatchSpec:
        """The paper scenario with randomised disturbances (amplitude x [0.5, 1.5], frequency
        [0.4, 1.6] rad/s, random phase) and +-30 % mass and inertia mismatch (the bench's batch)."""
        values = dict(disturbance_amplitude_scale=(0.5, 1.5), disturbance_frequency_rad_s=(0.4, 1.6),
                      random_phase=True, mass_scale=(0.7, 1.3), inertia_scale=(0.7, 1.3))
        values.update(changes)
        return cls(**values)

    @property
    def has_noise(self) -> bool:
        return any(v > 0.0 for v in (self.noise_position_m, self.noise_velocity_m_s, self.noise_angle_rad,
                                     self.noise_rate_rad_s))

    def sensor_noise(self, seed: int) -> SensorNoise:
        """The odometry noise of this spec (every channel of a group with the group's std), keyed by ``seed``."""
        return SensorNoise.from_groups(int(seed), position_std=[self.noise_position_m] * 3,
                                       velocity_std=[self.noise_velocity_m_s] * 3,
                                       attitude_std=[self.noise_angle_rad] * 3, rate_std=[self.noise_rate_rad_s] * 3)


@dataclass(frozen=True)
class MemberDraws:
    """The values the members fly with (arrays over members; axis order x, y, z, phi, theta, psi).

    Built by :func:`draw_members`; a test or a study may edit one (``dataclasses.replace``) and pass it to
    :func:`simulate_batch` to fly hand-picked members."""

    amplitude: np.ndarray  # (6, B) disturbance amplitude (configured x scale)
    frequency_rad_s: np.ndarray  # (6, B)
    phase_rad: np.ndarray  # (6, B)
    mass_scale: np.ndarray  # (B,) the plant's uncertainty.mass_scale
    inertia_scale: np.ndarray  # (B,) the plant's uncertainty.inertia_scale
    initial_state: np.ndarray  # (12, B)

    @property
    def size(self) -> int:
        return int(self.mass_scale.shape[0])


# Per-member uniform draws, fixed layout (every member draws all of them, whatever the spec).
_U_AMPLITUDE = slice(0, 6)
_U_FREQUENCY = slice(6, 12)
_U_PHASE = slice(12, 18)
_U_MASS = 18
_U_INERTIA = 19
_U_POSITION = slice(20, 23)
_U_ATTITUDE = slice(23, 26)
_U_COUNT = 26
_DRAW_STREAM = 0


def _member_rng(seed: int, member: int, stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(member), stream)))


def _scaled(r: Range, u):
    lo, hi = r
    return lo + (hi - lo) * u  # exactly lo when the range is empty


def draw_members(config: RunConfig, spec: BatchSpec, size: int, seed: int, first_member: int = 0) -> MemberDraws:
    """Draw members ``first_member .. first_member + size - 1`` of (config, spec, seed)."""
    if int(size) != size or size < 1:
        raise ValueError(f"size must be an integer >= 1, got {size!r}")
    if int(first_member) != first_member or first_member < 0:
        raise ValueError(f"first_member must be an integer >= 0, got {first_member!r}")
    values = config.node("plant")
    u = np.stack([_member_rng(seed, first_member + m, _DRAW_STREAM).random(_U_COUNT) for m in range(size)],
                 axis=1)  # (26, B)
    amplitude = np.asarray(values["disturbance.amplitude"], dtype=float)[:, None] * _scaled(
        spec.disturbance_amplitude_scale, u[_U_AMPLITUDE])
    if spec.disturbance_frequency_rad_s is None:
        frequency = np.repeat(np.asarray(values["disturbance.frequency_rad_s"], dtype=float)[:, None], size, 1)
    else:
        frequency = _scaled(spec.disturbance_frequency_rad_s, u[_U_FREQUENCY])
    if spec.random_phase:
        phase = 2.0 * math.pi * u[_U_PHASE]
    else:
        phase = np.repeat(np.asarray(values["disturbance.phase_rad"], dtype=float)[:, None], size, 1)
    state0 = np.repeat(np.asarray(values["initial_state"], dtype=float)[:, None], size, 1)
    state0[X:Z + 1] += _scaled(spec.initial_position_offset_m, u[_U_POSITION])
    state0[PHI:PSI + 1] += _scaled(spec.initial_attitude_offset_rad, u[_U_ATTITUDE])
    return MemberDraws(
        amplitude=amplitude,
        frequency_rad_s=frequency,
        phase_rad=phase,
        mass_scale=values["uncertainty.mass_scale"] * _scaled(spec.mass_scale, u[_U_MASS]),
        inertia_scale=values["uncertainty.inertia_scale"] * _scaled(spec.inertia_scale, u[_U_INERTIA]),
        initial_state=state0,
    )


def batch_plant(config: RunConfig, draws: MemberDraws, first_member: int = 0) -> QuadrotorPlant:
    """The batch plant (ARRAY backend) of the drawn members, reset to their initial states."""
    values = dict(config.node("plant"))
    values["disturbance.amplitude"] = list(draws.amplitude)
    values["disturbance.frequency_rad_s"] = list(draws.frequency_rad_s)
    values["disturbance.phase_rad"] = list(draws.phase_rad)
    values["uncertainty.mass_scale"] = draws.mass_scale
    values["uncertainty.inertia_scale"] = draws.inertia_scale
    plant = plant_from_params(values, ARRAY, batch_size=draws.size, gust_member=first_member)
    plant.reset(list(draws.initial_state))
    return plant


@dataclass
class BatchResult:
    """Per-member outcome of :func:`simulate_batch`. Arrays have one entry per member; error statistics
    are NaN for failed members."""

    spec: BatchSpec
    seed: int
    first_member: int
    draws: MemberDraws
    duration_s: float
    settle_s: float
    ticks: int  # ticks stepped (fewer than planned when every member failed early)
    samples: int  # error samples per completed member (ticks with t_k >= settle_s)
    wall_time_s: float
    status: np.ndarray  # (B,) str: "completed", "tracking_lost" or a LIMIT_STATUSES name
    failure_time_s: np.ndarray  # (B,) time of the first broken limit or lost axis, NaN when completed
    lost_axis: np.ndarray  # (B,) str: the axis a tracking_lost member lost first ("" otherwise)
    rmse: dict[str, np.ndarray] = field(default_factory=dict)  # axis -> (B,)
    max_abs: dict[str, np.ndarray] = field(default_factory=dict)  # axis -> (B,)
    observer_rmse: dict[str, np.ndarray] = field(default_factory=dict)  # phi/theta/psi -> (B,)
    observer_max_abs: dict[str, np.ndarray] = field(default_factory=dict)
    # Control figures of compute_metrics, over every tick flown (not only after settling): RMS and
    # chattering (total variation per second) per input u1..u4, and the time with a rotor at a limit.
    effort_rms: dict[str, np.ndarray] = field(default_factory=dict)  # input -> (B,)
    chattering: dict[str, np.ndarray] = field(default_factory=dict)  # input -> (B,)
    saturation_time_s: np.ndarray | None = None  # (B,)

    @property
    def size(self) -> int:
        return int(self.status.shape[0])

    @property
    def completed(self) -> np.ndarray:
        """Members that reached the end and tracked (the verdict of quad_common.metrics)."""
        return self.status == COMPLETED

    @property
    def flown(self) -> np.ndarray:
        """Members that reached the end, tracked or not: the error statistics cover these."""
        return (self.status == COMPLETED) | (self.status == TRACKING_LOST)

    @property
    def n_flown(self) -> int:
        return int(np.count_nonzero(self.flown))

    @property
    def n_completed(self) -> int:
        return int(np.count_nonzero(self.completed))

    @property
    def n_failed(self) -> int:
        return self.size - self.n_completed

    @property
    def success_rate(self) -> float:
        return self.n_completed / self.size

    @property
    def runs_per_s(self) -> float:
        return self.size / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def failure_counts(self) -> dict[str, int]:
        """Failed members per status name."""
        return dict(Counter(str(s) for s in self.status[~self.completed]))

    def member_metrics(self, m: int) -> dict:
        """Member m's figures, shaped like the ``tracking`` and ``observer`` parts of compute_metrics."""
        return {
            "status": str(self.status[m]),
            "failure_time_s": float(self.failure_time_s[m]),
            "tracking": {a: {"rmse": float(self.rmse[a][m]), "max_abs": float(self.max_abs[a][m])} for a in AXES},
            "observer": {a: {"rmse": float(self.observer_rmse[a][m]),
                             "max_abs": float(self.observer_max_abs[a][m])} for a in OBSERVER_AXES},
        }

    def summary(self) -> dict:
        """Statistics over the members that reached the end (tracked or not): per axis mean, median, 95th
        percentile and max of the RMSE, and max of max |e|."""
        ok = self.flown
        out = {"size": self.size, "completed": self.n_completed, "flown": self.n_flown, "failed": self.n_failed,
               "success_rate": self.success_rate, "failures": self.failure_counts(), "tracking": {}}
        for a in AXES:
            r, mx = self.rmse[a][ok], self.max_abs[a][ok]
            out["tracking"][a] = ({"rmse_mean": float(np.mean(r)), "rmse_median": float(np.median(r)),
                                   "rmse_p95": float(np.percentile(r, 95)), "rmse_max": float(np.max(r)),
                                   "max_abs_max": float(np.max(mx))} if r.size else
                                  dict.fromkeys(("rmse_mean", "rmse_median", "rmse_p95", "rmse_max",
                                                 "max_abs_max"), math.nan))
        return out

    def summary_table(self) -> str:
        s = self.summary()
        lines = [f"{s['completed']}/{s['size']} completed and tracked ({100.0 * s['success_rate']:.1f} %)"
                 + (f"; failures: {s['failures']}" if s["failures"] else ""),
                 f"{'axis':<6} {'RMSE mean':>10} {'median':>10} {'p95':>10} {'max':>10} {'max|e|':>10}"]
        for a, m in s["tracking"].items():
            lines.append(f"{a:<6} {m['rmse_mean']:10.4g} {m['rmse_median']:10.4g} {m['rmse_p95']:10.4g} "
                         f"{m['rmse_max']:10.4g} {m['max_abs_max']:10.4g}")
        return "\n".join(lines)


_SIG = {name: i for i, name in enumerate(SIGNALS)}
_DESIRED = tuple(_SIG[TRACKED_AXES[a][1]] for a in AXES)  # x_d, y_d, z_d, phi_d, theta_d, psi_d in a row
_ACTUAL = (X, Y, Z, PHI, THETA, PSI)  # state indices of the tracked axes
_ESTIMATE = tuple(_SIG[f"d_hat_{a}"] for a in OBSERVER_AXES)
_TRUE_D = tuple(_SIG[f"d_{a}"] for a in OBSERVER_AXES)
INPUTS = ("u1", "u2", "u3", "u4")
_INPUT = tuple(_SIG[u] for u in INPUTS)
_ROTOR = tuple(_SIG[w] for w in ROTOR_SIGNALS)


def _member_slice(draws: MemberDraws, start: int, stop: int) -> MemberDraws:
    """Members start .. stop - 1 of ``draws``."""
    return MemberDraws(**{f.name: getattr(draws, f.name)[..., start:stop] for f in dataclasses.fields(draws)})


def _joined(parts: list[BatchResult], draws: MemberDraws, wall: float) -> BatchResult:
    """One result of consecutive member ranges flown apart (same config, spec, seed, duration)."""
    first = parts[0]

    def cat(name):
        return np.concatenate([getattr(p, name) for p in parts])

    def cat_axes(name):
        return {a: np.concatenate([getattr(p, name)[a] for p in parts]) for a in getattr(first, name)}

    return BatchResult(
        spec=first.spec, seed=first.seed, first_member=first.first_member, draws=draws,
        duration_s=first.duration_s, settle_s=first.settle_s, ticks=max(p.ticks for p in parts),
        samples=max(p.samples for p in parts), wall_time_s=wall, status=cat("status"),
        failure_time_s=cat("failure_time_s"), lost_axis=cat("lost_axis"), rmse=cat_axes("rmse"),
        max_abs=cat_axes("max_abs"), observer_rmse=cat_axes("observer_rmse"),
        observer_max_abs=cat_axes("observer_max_abs"))


def _fly_part(args):
    config, spec, seed, first_member, duration, settle_s, draws = args
    return simulate_batch(config, spec, seed=seed, first_member=first_member, duration=duration,
                          settle_s=settle_s, draws=draws)


def _simulate_in_processes(config, spec, size, seed, first_member, duration, settle_s, draws, processes) -> BatchResult:
    """simulate_batch with ``processes`` > 1: consecutive ranges of members, each a batch of its own in a forked
    worker process, joined."""
    if draws is None:
        draws = draw_members(config, BatchSpec() if spec is None else spec, size, seed, first_member)
    bounds = np.linspace(0, draws.size, min(processes, draws.size) + 1).round().astype(int)
    jobs = [(config, spec, seed, first_member + int(lo), duration, settle_s, _member_slice(draws, lo, hi))
            for lo, hi in zip(bounds[:-1], bounds[1:])]
    start = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(len(jobs), mp_context=multiprocessing.get_context("fork")) as pool:
        parts = list(pool.map(_fly_part, jobs))
    return _joined(parts, draws, time.perf_counter() - start)


@dataclass
class _Sums:
    """What simulate_batch accumulated over the ticks, per member: squared and peak tracking and observer
    errors (after the settling window), squared inputs and their total variation, ticks at a rotor limit."""

    sum_sq: np.ndarray
    max_abs: np.ndarray
    obs_sum_sq: np.ndarray
    obs_max: np.ndarray
    input_sum_sq: np.ndarray
    input_variation: np.ndarray
    saturated_ticks: np.ndarray

    @classmethod
    def zeros(cls, size: int) -> _Sums:
        return cls(np.zeros((len(AXES), size)), np.zeros((len(AXES), size)), np.zeros((len(OBSERVER_AXES), size)),
                   np.zeros((len(OBSERVER_AXES), size)), np.zeros((len(INPUTS), size)), np.zeros((len(INPUTS), size)),
                   np.zeros(size))


def _batch_result(spec, seed, first_member, draws, duration, settle_s, cascade, samples, wall, timing, codes,
                  lost_axis, lost_time, failure_time, alive, sums: _Sums) -> BatchResult:
    """The BatchResult of simulate_batch's sums: statuses, failure times, and the statistics (NaN for failed
    members and when nothing was sampled)."""
    sum_sq, max_abs, obs_sum_sq, obs_max = sums.sum_sq, sums.max_abs, sums.obs_sum_sq, sums.obs_max
    input_sum_sq, input_variation, saturated_ticks = sums.input_sum_sq, sums.input_variation, sums.saturated_ticks
    status_names = np.array([(COMPLETED if axis < 0 else TRACKING_LOST) if c == 0 else status_name(c)
                             for c, axis in zip(codes, lost_axis)])
    lost = status_names == TRACKING_LOST
    failure_time[lost] = lost_time[lost]
    axes = np.array([AXES[a] if flag else "" for a, flag in zip(lost_axis, lost)])
    def finish(values):  # (n, B) statistics; NaN for failed members and when nothing was sampled
        out = values if samples else np.full_like(values, math.nan)
        out[:, ~alive] = math.nan
        return out

    with np.errstate(invalid="ignore"):
        rmse = finish(np.sqrt(sum_sq / max(samples, 1)))
        obs_rmse = finish(np.sqrt(obs_sum_sq / max(samples, 1)))
    peak, obs_peak = finish(max_abs), finish(obs_max)
    flown_ticks = cascade.tick
    with np.errstate(invalid="ignore"):
        effort = finish(np.sqrt(input_sum_sq / max(flown_ticks, 1)))
        # compute_metrics divides the total variation by the logged span t[-1] - t[0] = (ticks - 1) dt.
        span = (flown_ticks - 1) * timing.dt
        chatter = finish(input_variation / span if span > 0 else np.full_like(input_variation, math.nan))
    saturation = finish(saturated_ticks[None, :] * timing.dt)[0]
    return BatchResult(
        spec=spec, seed=int(seed), first_member=int(first_member), draws=draws, duration_s=float(duration),
        settle_s=float(settle_s), ticks=cascade.tick, samples=samples, wall_time_s=wall,
        status=status_names, failure_time_s=failure_time, lost_axis=axes,
        rmse={a: rmse[i] for i, a in enumerate(AXES)},
        max_abs={a: peak[i] for i, a in enumerate(AXES)},
        observer_rmse={a: obs_rmse[i] for i, a in enumerate(OBSERVER_AXES)},
        observer_max_abs={a: obs_peak[i] for i, a in enumerate(OBSERVER_AXES)},
        effort_rms={u: effort[i] for i, u in enumerate(INPUTS)},
        chattering={u: chatter[i] for i, u in enumerate(INPUTS)},
        saturation_time_s=saturation,
    )


def simulate_batch(config: RunConfig, spec: BatchSpec | None = None, size: int = 1, seed: int = 0, *,
                   first_member: int = 0, duration: float | None = None, settle_s: float | None = None,
                   draws: MemberDraws | None = None, processes: int = 1) -> BatchResult:
    """Fly members ``first_member .. first_member + size - 1`` of (config, spec, seed) as one batch.

    ``duration`` defaults to the plant's ``duration_s``; ``settle_s`` (default ``graph.tracking.settle_s``)
    is the settling window of :func:`quad_common.metrics.compute_metrics` and of the tracking verdict,
    whose bounds are the configured ``graph.tracking.*``. ``draws`` replaces the drawn values (then ``size``
    is taken from it); the sensor noise still comes from (spec, seed) (members first_member, ...).

    ``processes`` > 1 splits the members into that many consecutive ranges, each flown as a batch of its
    own in a forked worker process (the machine's cores; a member does not depend on the others, so the
    result is the one batch's up to the round-off of another array length), and joins the results. Forked,
    not spawned, so that it works from any script (``python -c``, stdin) and starts at once; so call it from
    a plain process (a script, the bench), not from inside one that runs threads of its own."""
    if processes > 1:
        return _simulate_in_processes(config, spec, size, seed, first_member, duration, settle_s, draws, processes)
    spec = BatchSpec() if spec is None else spec
    bounds = TrackingBounds.from_params(config.node("plant"))
    if settle_s is not None:
        bounds = TrackingBounds(settle_s, bounds.max_error)
    settle_s = bounds.settle_s
    if draws is None:
        draws = draw_members(config, spec, size, seed, first_member)
    size = draws.size
    plant = batch_plant(config, draws, first_member)
    noise = spec.sensor_noise(seed) if spec.has_noise else noise_from_params(config.node("plant"))
    cascade = Cascade(config, ops=ARRAY, plant=plant, message_roundtrip=False, noise=noise,
                      noise_member=np.arange(first_member, first_member + size, dtype=np.uint64))
    timing = cascade.timing
    duration = config.node("plant")["duration_s"] if duration is None else duration
    ticks = int(round(duration * timing.inner_rate_hz))

    sums = _Sums.zeros(size)
    codes = np.zeros(size, dtype=np.int8)
    failure_time = np.full(size, math.nan)
    alive = np.ones(size, dtype=bool)
    lost_axis = np.full(size, -1, dtype=np.int8)  # index into AXES of the first axis beyond its bound
    lost_time = np.full(size, math.nan)
    samples = 0
    previous_input = None
    rotor_max = config.node("plant")["model.rotor_speed_max"]
    rotor_tol = ROTOR_LIMIT_TOLERANCE * rotor_max  # the rule of metrics.rotor_saturation
    start = time.perf_counter()
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        for k in range(ticks):
            true = cascade.plant.state  # at t_k; the plant replaces (never mutates) this list when it steps
            signals = cascade.step()
            u = stack_rows([signals[i] for i in _INPUT], (size,))  # (4, B)
            sums.input_sum_sq += u * u
            if previous_input is not None:
                sums.input_variation += np.abs(u - previous_input)
            previous_input = u
            w = stack_rows([signals[i] for i in _ROTOR], (size,))
            sums.saturated_ticks += ((w <= rotor_tol) | (w >= rotor_max - rotor_tol)).any(axis=0)
            if signals[0] >= settle_s:
                e = stack_rows([true[i] - signals[j] for i, j in zip(_ACTUAL, _DESIRED)], (size,))  # (6, B)
                e[5] = np.remainder(e[5] + math.pi, 2.0 * math.pi) - math.pi  # psi wrapped, as in metrics
                sums.sum_sq += e * e
                np.maximum(sums.max_abs, np.abs(e), out=sums.max_abs)
                d = stack_rows([signals[i] - signals[j] for i, j in zip(_ESTIMATE, _TRUE_D)], (size,))
                sums.obs_sum_sq += d * d
                np.maximum(sums.obs_max, np.abs(d), out=sums.obs_max)
                samples += 1
                exceeded = stack_rows(tracking_exceeded(signals[0], e, bounds), (size,))  # (6, B)
                newly_lost = (lost_axis < 0) & exceeded.any(axis=0)
                if newly_lost.any():
                    lost_axis[newly_lost] = np.argmax(exceeded[:, newly_lost], axis=0)
                    lost_time[newly_lost] = signals[0]
            status = cascade.check()
            new = alive & (status != 0)
            if new.any():
                codes[new] = status[new]
                failure_time[new] = timing.tick_time(k + 1)
                alive &= ~new
                if not alive.any():
                    break
    wall = time.perf_counter() - start

    return _batch_result(spec, seed, first_member, draws, duration, settle_s, cascade, samples, wall, timing, codes,
                         lost_axis, lost_time, failure_time, alive, sums)


