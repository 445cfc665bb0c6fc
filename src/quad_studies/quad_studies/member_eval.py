"""Fly scenario-distribution members with candidate configurations, batched where the batch simulator
can, and reduce each member to the figures the tuner scores and ``quad compare --distribution`` reports.

:func:`fly_and_measure` is a study-engine evaluation function (quad_studies.study): ``context`` maps a
variant (a scheme with its gains: a tuner's trial, a compare column) to its RunConfig, each item's
payload is a member's ParameterLayer (quad_bringup.distribution). Within a chunk, the members of one
variant whose configurations differ only in what :class:`quad_studies.batch.MemberDraws` varies
(disturbance amplitude, frequency and phase, mass and inertia scale, initial state) fly as one batch
(:func:`quad_studies.batch.simulate_batch`, NumPy array backend); so a distribution whose trajectories
have no drawn parameters and that draws no sensor noise or gust batches into one batch per trajectory.
A group smaller than :data:`BATCH_MIN` flies member by member on the scalar oracle
(quad_bringup.simulator.simulate), which is faster for so few members (measured: a batch of one costs
about 7x a scalar run, a batch of 16 about as much as 16 scalar runs; docs/tuning.md).

The two paths compute the same figures with the same rules (the RMSE after the settling window, the
tracking verdict of graph.tracking.*, RMS and total variation per second of each input over the run,
the time with a rotor at a limit), both without the message conversions (the batch has none). A member
flown alone agrees to 1e-12; in a batch with others, NumPy rounds some functions differently for
another array length and the switching laws amplify it: measured 1e-7 relative on the position RMSE
and up to 1e-3 on the small attitude errors (test_tune.py). Which path a member takes depends only on
the chunk (the job list), never on the engine, so every engine gives identical results.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from quad_bringup.graph_config import RunConfig, with_layer
from quad_common.metrics import COMPLETED, FLOWN, TRACKED_AXES

AXES = tuple(TRACKED_AXES)
INPUTS = ("u1", "u2", "u3", "u4")
# Plant parameters a batch varies member by member (batch.MemberDraws); everything else must agree.
BATCHED_PLANT = ("disturbance.amplitude", "disturbance.frequency_rad_s", "disturbance.phase_rad",
                 "uncertainty.mass_scale", "uncertainty.inertia_scale", "initial_state")
BATCH_MIN = 12  # a smaller group flies on the scalar oracle (see the module docstring)


def batch_key(config: RunConfig) -> str:
    """What must be equal for two member configurations to share a batch."""
    values = {node: v for node, v in config.values.items() if node != "plant"}
    values["plant"] = {k: v for k, v in config.node("plant").items() if k not in BATCHED_PLANT}
    return repr(sorted((node, sorted(v.items())) for node, v in values.items()))


def _nan_outcome(status: str, end_time: float) -> dict:
    return {"status": status, "end_time_s": end_time, "rmse": dict.fromkeys(AXES, math.nan),
            "effort_rms": dict.fromkeys(INPUTS, math.nan), "chattering": dict.fromkeys(INPUTS, math.nan),
            "saturation_time_s": math.nan}


def fly_scalar(config: RunConfig) -> dict:
    """One member on the in-process oracle: its outcome (status after the tracking verdict, figures)."""
    from quad_bringup.simulator import simulate
    from quad_common.metrics import TrackingBounds, compute_metrics, tracked_status, tracking_verdict

    result = simulate(config, message_roundtrip=False)  # the batch's arithmetic: both paths agree to 1e-9
    status = result.status
    if status != COMPLETED or result.ticks < 2:
        return _nan_outcome(status, result.end_time)
    plant = config.node("plant")
    bounds = TrackingBounds.from_params(plant)
    status, _ = tracked_status(status, tracking_verdict(result.log, bounds))
    m = compute_metrics(result.log, bounds.settle_s, rotor_speed_max=plant["model.rotor_speed_max"])
    return {"status": status, "end_time_s": result.end_time,
            "rmse": {a: m["tracking"][a]["rmse"] for a in AXES},
            "effort_rms": {u: m["control"][u]["rms"] for u in INPUTS},
            "chattering": {u: m["control"][u]["chattering"] for u in INPUTS},
            "saturation_time_s": m["rotors"]["any"]["time_s"]}


def fly_batch(configs: list[RunConfig]) -> list[dict]:
    """Members whose configurations share a :func:`batch_key`, as one batch; outcomes in order."""
    from quad_studies.batch import MemberDraws, simulate_batch

    plants = [c.node("plant") for c in configs]

    def column(name):
        return np.array([p[name] for p in plants], dtype=float).T

    draws = MemberDraws(amplitude=column("disturbance.amplitude"),
                        frequency_rad_s=column("disturbance.frequency_rad_s"),
                        phase_rad=column("disturbance.phase_rad"),
                        mass_scale=column("uncertainty.mass_scale"),
                        inertia_scale=column("uncertainty.inertia_scale"), initial_state=column("initial_state"))
    result = simulate_batch(configs[0], draws=draws)
    out = []
    for m in range(result.size):
        status = str(result.status[m])
        end = float(result.duration_s if status in FLOWN else result.failure_time_s[m])
        if status not in FLOWN:
            out.append(_nan_outcome(status, end))
            continue
        out.append({"status": status, "end_time_s": end,
                    "rmse": {a: float(result.rmse[a][m]) for a in AXES},
                    "effort_rms": {u: float(result.effort_rms[u][m]) for u in INPUTS},
                    "chattering": {u: float(result.chattering[u][m]) for u in INPUTS},
                    "saturation_time_s": float(result.saturation_time_s[m])})
    return out


def fly_and_measure(context: Mapping[str, RunConfig], chunk) -> dict:
    """The study engine's evaluation function: {job: outcome} for the chunk's (job, member layer) items."""
    groups: dict[str, list] = {}
    for job, layer in chunk:
        config = with_layer(context[job.variant], layer)
        groups.setdefault(batch_key(config), []).append((job, config))
    out = {}
    for members in groups.values():
        if len(members) >= BATCH_MIN:
            outcomes = fly_batch([c for _, c in members])
        else:
            outcomes = [fly_scalar(c) for _, c in members]
        out.update({job: o for (job, _), o in zip(members, outcomes)})
    return out
