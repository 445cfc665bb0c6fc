"""scripts/study_robustness.py: its worker pool gives the serial run's results, in the configurations' order."""

import importlib.util
import sys
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "study_robustness.py"


def load_script(monkeypatch):
    monkeypatch.syspath_prepend(str(SCRIPT.parent))  # it imports its sibling scripts, as when run directly
    spec = importlib.util.spec_from_file_location("study_robustness", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    # Registered, so that its task functions pickle by name to the (forked) workers.
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    return module


def test_worker_pool_reproduces_the_serial_study_in_order(monkeypatch):
    study = load_script(monkeypatch)
    # A small study: two sweeps of two levels, 3 noise members a level, 0.6 s flights settled after 0.2 s.
    monkeypatch.setattr(study, "SWEEPS", {"mass": ("mass", (0.8, 1.2)), "noise": ("noise", (0.0, 4.0))})
    monkeypatch.setattr(study, "NOISE_MEMBERS", 3)
    keys = (("proposed", "prioritized"), ("pid", "none"))
    cfgs = {(s, a): study.load_run_config("paper", ["plant.duration_s=0.6", "/**.graph.tracking.settle_s=0.2",
                                                    f"attitude_controller.allocation={a}"], scheme=s)
            for s, a in keys}
    seen = []
    mc_serial, sweeps_serial, _ = study.run_study(cfgs, members=5, seed=3, jobs=1,
                                                  progress=lambda name, r: seen.append(name))
    mc_pooled, sweeps_pooled, mc_time = study.run_study(cfgs, members=5, seed=3, jobs=2,
                                                        progress=lambda name, r: None)

    assert list(mc_pooled) == list(keys)
    for key in keys:
        a, b = mc_serial[key], mc_pooled[key]
        assert a.size == 5 and list(a.status) == list(b.status)
        for axis in study.AXES:
            assert np.all(np.isfinite(a.rmse[axis]))
            np.testing.assert_array_equal(a.rmse[axis], b.rmse[axis])
    assert list(sweeps_pooled) == ["mass", "noise"]
    for factor in ("mass", "noise"):
        assert list(sweeps_pooled[factor]) == list(keys)
        np.testing.assert_equal(sweeps_pooled[factor], sweeps_serial[factor])  # NaN equal to NaN
        assert len(sweeps_pooled[factor]["pid", "none"]) == 2  # one row per level
    assert [len(row[0]) for row in sweeps_pooled["noise"]["proposed", "prioritized"]] == [3, 3]
    assert mc_time == sum(r.wall_time_s for r in mc_pooled.values()) > 0.0
    # One progress line per batch: per key the Monte Carlo batch, the mass sweep and the two noise levels.
    assert len(seen) == 2 * (1 + 1 + 2)
