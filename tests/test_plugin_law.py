"""A third-party law, installed as a plugin, flies the real graph over DDS (issue 12).

The example package (examples/quad_example_pd: one attitude law in one file and its entry point) is
pip-installed, offline, into a temporary directory that only this test puts on the path (PYTHONPATH, which
the graph's node processes inherit); the venv itself is not touched. It is selected with
``controller=pd`` like a built-in law, recorded, checked against the in-process oracle (which finds it
through the same entry point) and checked with ``quad replay --check attitude``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quad_common import law_plugins

pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "quad_example_pd"
DURATION = 2.0  # s: the 1 m steps are well under way


@pytest.fixture(scope="module")
def plugin_path(tmp_path_factory):
    target = tmp_path_factory.mktemp("plugin-site")
    source = tmp_path_factory.mktemp("plugin-source") / EXAMPLE.name
    shutil.copytree(EXAMPLE, source)  # the build writes beside the sources: not into the repository
    # --no-index --no-build-isolation: offline, built with the venv's setuptools; the package has no dependencies.
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-index", "--no-deps",
                    "--no-build-isolation", "--target", str(target), str(source)], check=True)
    patch = pytest.MonkeyPatch()
    patch.syspath_prepend(str(target))
    patch.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(target), os.environ.get("PYTHONPATH")) if p))
    law_plugins._CACHE.clear()
    yield target
    patch.undo()
    law_plugins._CACHE.clear()


def test_the_plugin_is_found_with_its_distribution(plugin_path):
    origins = {p.spec.name: p.origin for p in law_plugins.discover("attitude")}
    assert origins["pd"] == "entry point 'pd = quad_example_pd:LAW' of quad-example-pd 0.1.0"


@pytest.fixture(scope="module")
def pd_run(plugin_path, record_graph_run):
    return record_graph_run(DURATION, "attitude_controller.controller=pd", "attitude_controller.use_observer=false",
                            run_id="pd")


def test_the_plugin_flies_the_graph_and_the_bag_equals_the_oracle(pd_run):
    from quad_bringup.graph_config import load_run_config
    from quad_bringup.simulator import simulate
    from quad_common.shared_params import timing_from_params
    from quad_recording.bag_signals import signal_log

    metrics = json.loads((pd_run / "metrics.json").read_text())
    assert metrics["exit_status"] == "completed" and metrics["controllers"]["attitude"] == "pd"
    assert metrics["messages_lost"] == 0
    summary = json.loads((pd_run / "nodes" / "attitude_controller.json").read_text())
    assert summary["law_failures"] == 0
    config = load_run_config("paper", [f"plant.duration_s={DURATION}", "attitude_controller.controller=pd",
                                       "attitude_controller.use_observer=false"])
    oracle = simulate(config).log
    ticks = round(DURATION * 500)
    recorded = signal_log(pd_run / "bag", timing_from_params(config.node("plant")), 0.25, ticks=ticks)
    for name, values in oracle.items():
        assert np.array_equal(recorded[name], values), name
    # It tracks: the last second's attitude errors stay small (PD with drift cancellation, no observer).
    late = oracle["t"] >= DURATION - 1.0
    assert np.max(np.abs(oracle["phi"][late] - oracle["phi_d"][late])) < 0.05


def test_replay_check_of_the_plugin_law_agrees(pd_run):
    out = subprocess.run([sys.executable, "-m", "quad_cli.cli", "replay", str(pd_run), "--check", "attitude"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "MATCH" in out.stdout and "bit-identical: yes" in out.stdout
