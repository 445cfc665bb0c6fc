"""``quad compare`` through the graph: two schemes, each a real run over DDS, checked against the oracle."""

from __future__ import annotations

import json

import pytest

from quad_cli import cli

pytestmark = pytest.mark.graph
DURATION = 0.6  # s: 300 ticks; long enough for every topic, short enough for two graph runs


def test_a_graph_comparison_records_each_scheme_and_matches_the_oracle(tmp_path):
    out = tmp_path / "cmp"
    code = cli.main(["compare", "--schemes", "proposed", "pid", "--duration", str(DURATION), "--out", str(out),
                     "--quiet"])
    summary = json.loads((out / "comparison.json").read_text())
    assert code == 0, summary
    assert summary["oracle_check"] == {"proposed": [], "pid": []}  # identical metrics, graph and oracle
    for scheme in ("proposed", "pid"):
        metrics = json.loads((out / "graph" / scheme / "metrics.json").read_text())
        assert metrics["exit_status"] == "completed" and metrics["messages_lost"] == 0
        assert metrics["scheme"] == scheme and (out / "graph" / scheme / "bag" / "metadata.yaml").is_file()
    # The two schemes fly differently, so a mix-up of runs would show in the table.
    graph = {s: json.loads((out / "graph" / s / "metrics.json").read_text()) for s in ("proposed", "pid")}
    assert graph["proposed"]["control"]["u2"]["rms"] != graph["pid"]["control"]["u2"]["rms"]  # (errors: < 2 s window)
    assert len(list((out / "figures").glob("*.png"))) == 6
    assert "| metric | proposed | pid |" in (out / "comparison.md").read_text()
