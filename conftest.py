"""Fixtures shared by the unit tests (src/*/test) and the graph tests (tests/)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def record_graph_run(tmp_path_factory):
    """``record(duration, *set_overrides, run_id="r", expect=0)``: fly a lockstep graph run over DDS
    (``quad run``, one process per node, recorded) into a fresh runs directory; returns its run directory.
    The exit code must be ``expect`` (0: completed, nothing lost)."""
    from quad_cli import cli

    def record(duration: float, *overrides: str, run_id: str = "r", expect: int = 0) -> Path:
        runs = tmp_path_factory.mktemp("runs")
        sets = [arg for override in overrides for arg in ("--set", override)]
        code = cli.main(["run", "--duration", str(duration), "--runs-dir", str(runs), "--run-id", run_id, "--quiet",
                         *sets])
        metrics = runs / run_id / "metrics.json"
        assert code == expect, metrics.read_text() if metrics.exists() else code
        return runs / run_id

    return record
