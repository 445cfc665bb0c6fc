"""The run API: :func:`run` flies a :class:`~quad_bringup.run_request.RunRequest` and returns where it wrote
its run directory and the run's exit code. ``quad run`` is this with a command line in front; ``quad
compare`` and the studies call it directly.

A graph run is quad_bringup.graph_run (one process per node over DDS, recorded); an in-process run is the
oracle (quad_bringup.simulator) with the same ``params.yaml`` and ``metrics.json`` and a signal log,
``signals.npz``, in place of the bag.
"""

from __future__ import annotations

import sys
from pathlib import Path

from quad_bringup.graph_config import active_controllers
from quad_bringup.run_request import RunOutcome, RunRequest
from quad_common.metrics import TrackingBounds, compute_metrics, metrics_table, tracked_status, tracking_verdict
from quad_common.params import ParameterError
from quad_recording.run_files import SIGNALS_FILE, make_run_dir, release_reserve, write_json


def run(request: RunRequest) -> RunOutcome:
    """Fly ``request``: the in-process oracle or the graph. Bad input raises ParameterError or QuadError
    before anything starts."""
    if request.in_process:
        if request.live:
            raise ParameterError("--live", "serves a graph run's topics; --in-process has none",
                                 source="the command line")
        return run_in_process(request)
    from quad_bringup.graph_run import run_graph  # rclpy and the launch machinery only for a graph run

    return run_graph(request)


def run_in_process(request: RunRequest) -> RunOutcome:
    """The in-process oracle: the same configuration, ``params.yaml`` and ``metrics.json`` as a graph run."""
    from quad_bringup.run_status import judge
    from quad_bringup.simulator import simulate

    config = request.load_config()
    run_dir = make_run_dir(Path(request.runs_dir), request.run_id, request.scenario)
    (run_dir / "params.yaml").write_text(config.dump())

    def progress(sim_t, wall):
        if not request.quiet:
            print(f"\r  sim t = {sim_t:6.2f} s   real-time factor {sim_t / max(wall, 1e-9):6.1f}", end="",
                  file=sys.stderr, flush=True)

    result = simulate(config, progress=progress)
    if not request.quiet:
        print(file=sys.stderr)
    plant_values = config.node("plant")
    bounds = TrackingBounds.from_params(plant_values)
    metrics = compute_metrics(result.log, bounds.settle_s, rotor_speed_max=plant_values["model.rotor_speed_max"])
    verdict = tracking_verdict(result.log, bounds)
    status, detail = tracked_status(result.status, verdict)
    summary = {
        "mode": "in-process",
        "scenario": request.scenario,
        "member": request.member,
        "scheme": request.scheme,
        "controllers": active_controllers(config),
        "exit_status": status,
        "detail": detail,
        "tracking_verdict": verdict,
        "infeasible_commands": result.extra.get("infeasible_commands", 0),
        "end_time_s": result.end_time,
        "ticks": result.ticks,
        "wall_time_s": result.wall_time_s,
        "real_time_factor": result.real_time_factor,
        **metrics,
    }
    judged = judge(summary)
    summary.update(exit_status=judged.status, verdict=judged.as_dict())
    # The signal log, for quad plot and quad bag info (there is no bag) and quad compare's figures.
    import numpy as np

    np.savez(run_dir / SIGNALS_FILE, **result.log)
    write_json(run_dir / "metrics.json", summary)
    release_reserve(run_dir)
    print(metrics_table(metrics))
    print(f"status {judged.status} at t = {result.end_time:.3f} s" + (f" ({detail})" if detail else "")
          + f"; real-time factor {result.real_time_factor:.1f}")
    print(f"wrote {run_dir}")
    return RunOutcome(run_dir, judged.exit_code)
