"""Bad input at the edges: unreadable, empty or malformed parameter and scenario files, unknown scenario
names, an existing run directory. Each gives a clear error (exit code 2, the file and the problem named)
and starts nothing: no run directory is created and earlier runs are left as they were."""

from __future__ import annotations

import shutil

import pytest

from quad_bringup.graph_config import CONFIG_DIR, load_run_config
from quad_cli import cli
from quad_common.params import ParameterError


def quad_run(tmp_path, capsys, *args, graph=True):
    runs = tmp_path / "runs"
    runs.mkdir(exist_ok=True)
    code = cli.main(["run", *([] if graph else ["--in-process"]), "--runs-dir", str(runs), "--quiet", *args])
    return code, capsys.readouterr().err, runs


@pytest.mark.parametrize("content, problem", [
    (b"", "must be a mapping"),
    (b"# only a comment\n", "must be a mapping"),
    (b"plant: {ros__parameters: {duration_s: 1.0\n", "is not valid YAML"),
    (b"plant:\n  - not a mapping\n", "has no 'ros__parameters'"),
    (b"plant: {ros__parameters: 3}\n", "'ros__parameters' must be a mapping"),
    (b"\xff\xfe\x00binary", "is not text"),
    (b"nobody: {ros__parameters: {gain: 1}}\n", "unknown node section"),
    (b"plant: {ros__parameters: {duration_s: .nan}}\n", "must be finite"),
])
@pytest.mark.parametrize("graph", [True, False], ids=["graph", "in-process"])
def test_a_bad_scenario_file_is_refused_naming_it(tmp_path, capsys, content, problem, graph):
    scenario = tmp_path / "bad.yaml"
    scenario.write_bytes(content)
    code, err, runs = quad_run(tmp_path, capsys, "--scenario", str(scenario), graph=graph)
    assert code == 2 and problem in err and str(scenario) in err, err
    assert list(runs.iterdir()) == []  # nothing started, no run directory


def test_a_scenario_that_is_a_directory_or_missing_is_refused(tmp_path, capsys):
    (tmp_path / "dir.yaml").mkdir()
    code, err, _ = quad_run(tmp_path, capsys, "--scenario", str(tmp_path / "dir.yaml"))
    assert code == 2 and "does not exist" in err
    code, err, _ = quad_run(tmp_path, capsys, "--scenario", "no-such-scenario")
    assert code == 2 and "unknown scenario 'no-such-scenario'" in err and "paper" in err


@pytest.mark.parametrize("content, problem", [
    (b"", "must be a mapping"),
    (b"plant: {ros__parameters: [\n", "is not valid YAML"),
])
def test_a_broken_parameter_file_in_the_config_dir_is_refused_naming_it(tmp_path, content, problem):
    config = tmp_path / "config"
    shutil.copytree(CONFIG_DIR, config)
    (config / "plant.yaml").write_bytes(content)
    with pytest.raises(ParameterError, match=problem) as err:
        load_run_config("paper", config_dir=config)
    assert str(config / "plant.yaml") in str(err.value)


def test_an_unreadable_parameter_file_is_refused(tmp_path):
    config = tmp_path / "config"
    shutil.copytree(CONFIG_DIR, config)
    (config / "altitude.yaml").unlink()
    (config / "altitude.yaml").mkdir()  # unreadable as a file, whoever runs the test (root too)
    with pytest.raises(ParameterError, match="cannot be read") as err:
        load_run_config("paper", config_dir=config)
    assert "altitude.yaml" in str(err.value)


def test_an_existing_graph_run_directory_is_refused_and_left_untouched(tmp_path, capsys):
    runs = tmp_path / "runs"
    (runs / "taken" / "bag").mkdir(parents=True)
    (runs / "taken" / "metrics.json").write_text("earlier run\n")
    code, err, _ = quad_run(tmp_path, capsys, "--run-id", "taken")
    assert code == 2 and "already exists" in err
    assert sorted(p.name for p in (runs / "taken").iterdir()) == ["bag", "metrics.json"]
    assert (runs / "taken" / "metrics.json").read_text() == "earlier run\n"
    assert list((runs / "taken" / "bag").iterdir()) == []
