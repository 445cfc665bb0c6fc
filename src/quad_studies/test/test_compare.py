"""Tests of ``quad compare``'s pieces (quad_studies.compare) and of an in-process comparison end to end.

The graph comparison (processes over DDS) is tested in tests/test_compare.py.
"""

from __future__ import annotations

import json

import pytest

from quad_cli import cli
from quad_studies.compare import comparison_table, format_value, metric_differences
from quad_studies.results_doc import BEGIN_MARKER, END_MARKER, CompareError, replace_section

DOC = "# Results\n\nintro\n\n" + BEGIN_MARKER + "\nold generated text\n" + END_MARKER + "\n\nhand-written analysis\n"


def test_replace_section_rewrites_only_between_the_markers():
    out = replace_section(DOC, "new table\n")
    assert out == "# Results\n\nintro\n\n" + BEGIN_MARKER + "\nnew table\n" + END_MARKER + "\n\nhand-written analysis\n"
    assert replace_section(out, "new table") == out  # regenerating in place changes nothing else


def test_replace_section_appends_to_a_file_without_markers():
    out = replace_section("# Results\ntext\n", "body")
    assert out == "# Results\ntext\n\n" + BEGIN_MARKER + "\nbody\n" + END_MARKER + "\n"
    assert replace_section(out, "body 2").count(BEGIN_MARKER) == 1


@pytest.mark.parametrize("text, reason", [
    ("a\n" + BEGIN_MARKER + "\nb\n", "1 begin and 0 end"),
    ("a\n" + END_MARKER + "\nb\n", "0 begin and 1 end"),
    (DOC + DOC, "2 begin and 2 end"),
    ("a\n" + END_MARKER + "\nb\n" + BEGIN_MARKER + "\n", "before its begin"),
])
def test_replace_section_refuses_broken_markers(text, reason):
    with pytest.raises(CompareError, match=reason):
        replace_section(text, "body")


def _metrics(rmse_x, settle_x, chatter_u1=1.0):
    axes = ("x", "y", "z", "phi", "theta", "psi")
    tracking = {a: {"rmse": 0.5, "max_abs": 1.0, "iae": 2.0, "settling_time_s": 0.1} for a in axes}
    tracking["x"] = {"rmse": rmse_x, "max_abs": 1.0, "iae": 2.0, "settling_time_s": settle_x}
    control = {u: {"rms": 1.0, "max_abs": 2.0, "chattering": chatter_u1 if u == "u1" else 3.0}
               for u in ("u1", "u2", "u3", "u4")}
    observer = {a: {"rmse": 0.01, "max_abs": 0.1} for a in ("phi", "theta", "psi")}
    rotors = {"any": {"saturated_ticks": 3, "time_s": 0.006}}
    return {"tracking": tracking, "control": control, "observer": observer, "rotors": rotors}


def _row(table: str, label: str) -> list[str]:
    line = next(ln for ln in table.splitlines() if ln.startswith(f"| {label} |"))
    return [cell.strip() for cell in line.strip("|").split("|")][1:]


def test_comparison_table_has_a_column_per_scheme_and_bolds_the_best():
    table = comparison_table({"b": _metrics(0.02, None, 5.0), "a": _metrics(0.01, 0.3, 7.0)})
    assert table.splitlines()[0] == "| metric | b | a |"  # the given order
    assert _row(table, "RMSE x [m]") == ["0.02", "**0.01**"]
    assert _row(table, "settling x [s]") == ["-", "0.3"]  # never settled: shown as -, never best
    assert _row(table, "chattering u1 [1/s]") == ["**5**", "7"]
    assert _row(table, "RMSE y [m]") == ["**0.5**", "**0.5**"]  # a tie marks both
    assert _row(table, "time with a rotor at a limit [s]") == ["**0.006**", "**0.006**"]
    old = {"a": _metrics(0.01, 0.3), "b": {k: v for k, v in _metrics(0.02, 0.3).items() if k != "rotors"}}
    assert _row(comparison_table(old), "time with a rotor at a limit [s]") == ["0.006", "-"]  # before telemetry
    # Values that print the same are equally best: the reader cannot tell them apart.
    near = comparison_table({"a": _metrics(0.012344, 0.3), "b": _metrics(0.012341, 0.3), "c": _metrics(0.01236, 0.3)})
    assert _row(near, "RMSE x [m]") == ["**0.01234**", "**0.01234**", "0.01236"]


def test_comparison_table_of_one_scheme_bolds_nothing():
    assert "**" not in comparison_table({"a": _metrics(0.01, 0.3)})


def test_metric_differences_names_each_differing_value():
    a, b = _metrics(0.01, 0.3), _metrics(0.01, 0.3)
    assert metric_differences(a, b) == []
    b["tracking"]["x"]["rmse"] = 0.010000000000000002
    del b["observer"]["psi"]
    diffs = metric_differences(a, b)
    assert diffs[0].startswith("tracking.x.rmse: graph 0.01 != oracle 0.010000000000000002")
    assert any(d.startswith("observer.psi.max_abs") for d in diffs) and len(diffs) == 3


@pytest.fixture(scope="module")
def in_process_comparison(tmp_path_factory):
    base = tmp_path_factory.mktemp("compare")
    docs = base / "docs"
    docs.mkdir()
    (docs / "results.md").write_text(DOC)
    out = base / "out"
    code = cli.main(["compare", "--in-process", "--schemes", "pid", "proposed", "--duration", "2.5", "--out",
                     str(out), "--update-docs", "--docs-dir", str(docs), "--quiet"])
    return code, out, docs


def test_an_in_process_comparison_writes_runs_figures_table_and_docs(in_process_comparison):
    code, out, docs = in_process_comparison
    assert code == 0
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figures == sorted(["fig3_position.png", "fig4_position_errors.png", "fig5_attitude.png",
                              "fig6_yaw_error.png", "fig7_control_inputs.png", "observer.png"])
    assert sorted(p.name for p in (docs / "figures").glob("*.png")) == figures
    text = (docs / "results.md").read_text()
    assert text.startswith("# Results\n\nintro\n\n" + BEGIN_MARKER)
    assert text.endswith(END_MARKER + "\n\nhand-written analysis\n")
    assert "old generated text" not in text
    section = (out / "comparison.md").read_text().strip()
    assert section in text
    # The table's numbers are those of each run's metrics.json, in the order of --schemes.
    table = section[section.index("| metric |"):]
    assert table.splitlines()[0] == "| metric | pid | proposed |"
    cells = _row(table, "RMSE z [m]")
    for scheme, cell in zip(("pid", "proposed"), cells):
        metrics = json.loads((out / "in-process" / scheme / "metrics.json").read_text())
        assert metrics["scheme"] == scheme
        assert cell.strip("*") == format_value(metrics["tracking"]["z"]["rmse"])


@pytest.mark.parametrize("argv, message", [
    (["--schemes", "pid", "pid"], "names a scheme twice"),
    (["--duration", "-1"], "--duration must be a positive"),
    (["--duration", "nan"], "--duration must be a positive"),
])
def test_bad_arguments_are_refused_before_anything_runs(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    assert cli.main(["compare", "--in-process", "--out", str(out), *argv]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_an_existing_output_directory_is_refused(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    assert cli.main(["compare", "--in-process", "--out", str(tmp_path)]) == 2
    assert "not an empty directory" in capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


def test_broken_docs_markers_are_refused_before_anything_runs(tmp_path, capsys):
    docs = tmp_path / "docs"
    docs.mkdir()
    broken = "# Results\n" + BEGIN_MARKER + "\nno end marker\n"
    (docs / "results.md").write_text(broken)
    out = tmp_path / "out"
    assert cli.main(["compare", "--in-process", "--out", str(out), "--update-docs", "--docs-dir", str(docs)]) == 2
    assert "1 begin and 0 end" in capsys.readouterr().err
    assert (docs / "results.md").read_text() == broken and not out.exists()


def test_a_failing_run_leaves_the_docs_alone(tmp_path, capsys):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_text(DOC)
    out = tmp_path / "out"
    code = cli.main(["compare", "--in-process", "--schemes", "pid", "--duration", "1", "--out", str(out),
                     "--update-docs", "--docs-dir", str(docs), "--scenario", str(_diverging_scenario(tmp_path))])
    err = capsys.readouterr().err
    assert code == 3
    assert "pid (in-process) did not complete cleanly" in err and "docs/ left unchanged" in err
    assert (docs / "results.md").read_text() == DOC and not (docs / "figures").exists()


def _diverging_scenario(tmp_path):
    path = tmp_path / "diverge.yaml"
    path.write_text("plant:\n  ros__parameters:\n    disturbance:\n      amplitude: [300.0, 300.0, 300.0, 300.0, "
                    "300.0, 300.0]\n")
    return path


def test_a_graph_run_that_differs_from_its_oracle_fails_the_comparison(tmp_path, capsys, monkeypatch):
    """The graph-against-oracle assertion of cmd_compare, without DDS: the 'graph' run is an oracle run
    whose metrics.json then has one value changed in its last bit."""
    from quad_bringup import graph_run, run_api

    def off_by_one_bit(request):
        outcome = run_api.run_in_process(request)
        path = tmp_path / "out" / "graph" / request.scheme / "metrics.json"
        metrics = json.loads(path.read_text())
        metrics["control"]["u3"]["rms"] *= 1.0 + 2.0**-52
        path.write_text(json.dumps(metrics))
        return outcome

    monkeypatch.setattr(graph_run, "run_graph", off_by_one_bit)
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_text(DOC)
    code = cli.main(["compare", "--schemes", "pid", "--duration", "0.5", "--out", str(tmp_path / "out"),
                     "--update-docs", "--docs-dir", str(docs), "--quiet"])
    err = capsys.readouterr().err
    assert code == 3
    assert "pid: graph and oracle differ: control.u3.rms" in err
    summary = json.loads((tmp_path / "out" / "comparison.json").read_text())
    assert summary["oracle_check"]["pid"] and summary["oracle_check"]["pid"][0].startswith("control.u3.rms")
    assert (docs / "results.md").read_text() == DOC
