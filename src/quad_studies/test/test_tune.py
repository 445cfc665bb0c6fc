"""quad tune: a tiny tuning is reproducible with its seed, resumes after an interruption without
repeating a finished trial, writes a gains file quad run accepts; bad input is one line and exit 2.
And the evaluation it runs on: the batch and the scalar path score a member alike."""

from __future__ import annotations

import json

import pytest

from quad_bringup.distribution import load_distribution
from quad_bringup.graph_config import load_run_config, with_layer
from quad_cli import cli
from quad_studies import tune
from quad_studies.member_eval import fly_batch, fly_scalar
from quad_studies.study import InProcessEngine

DIST = """\
distribution:
  scenario: paper
  seed: 3
  disturbance: {amplitude: [1.0, 2.5]}
  mass_scale: [0.9, 1.1]
  trajectories:
    - {name: paper}
    - {name: figure8, scenario: figure8}
"""
# 3 trials of 2 members, 2.5 s each (0.5 s after the settling window): a few seconds in all.
TINY = ["--budget", "6", "--members-per-trial", "2", "--duration", "2.5", "--in-process", "--quiet"]


@pytest.fixture(scope="module")
def dist_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("dist") / "train.yaml"
    path.write_text(DIST)
    return path


def _tune(dist_file, out, *extra, scheme="pid"):
    return cli.main(["tune", scheme, "--distribution", str(dist_file), "--out", str(out), *TINY, *extra])


def _history(out):
    report = json.loads((out / "report.json").read_text())
    return [(t["number"], t["cost"], t["point"]) for t in report["history"]], report["best"]["number"]


@pytest.fixture(scope="module")
def tuned(dist_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("tuned") / "pid"
    assert _tune(dist_file, out) == 0
    return out


def test_same_seed_same_trials_and_best_and_the_gains_file_flies(tuned, dist_file, tmp_path):
    again = tmp_path / "again"
    assert _tune(dist_file, again) == 0
    assert _history(again) == _history(tuned)
    history, best = _history(tuned)
    assert len(history) == 3 and history[0][0] == 0
    start = tune.check_space(load_run_config("paper", scheme="pid"),
                             tune.settings_from_args(cli.build_parser().parse_args(
                                 ["tune", "pid", "--distribution", str(dist_file), *TINY]))[0])
    assert history[0][2] == start  # trial 0 flies the shipped gains
    assert min(c for _, c, _ in history) == next(c for n, c, _ in history if n == best)
    for name in ("report.md", "convergence.png"):
        assert (tuned / name).stat().st_size > 0
    gains = tuned / "pid.yaml"
    runs = tmp_path / "runs"
    assert cli.main(["run", "--in-process", "--params", str(gains), "--duration", "0.5", "--runs-dir", str(runs),
                     "--run-id", "r", "--quiet"]) == 0
    params = (runs / "r" / "params.yaml").read_text()
    best_point = dict((n, p) for n, _, p in history)[best]
    assert f"rate_gain: [{best_point['attitude_controller.pid.rate_gain']!r}" in params


class _Interrupting(InProcessEngine):
    """An in-process engine that raises KeyboardInterrupt in its ``fail_at``-th map call (a trial in
    flight), and counts the trials it was asked to fly."""

    def __init__(self, fail_at=None):
        self.fail_at, self.calls = fail_at, 0

    def map(self, evaluate, context, items, chunk_size=None, progress=None):
        self.calls += 1
        if self.calls == self.fail_at:
            raise KeyboardInterrupt
        return super().map(evaluate, context, items, chunk_size, progress)


def test_interrupted_tuning_resumes_without_repeating_a_trial(tuned, dist_file, tmp_path, monkeypatch):
    args = cli.build_parser().parse_args(["tune", "pid", "--distribution", str(dist_file), *TINY])
    settings, dist = tune.settings_from_args(args)
    out = tmp_path / "resumed"
    out.mkdir()
    first = _Interrupting(fail_at=2)  # trial 0 completes, trial 1 is in flight
    with pytest.raises(KeyboardInterrupt):
        tune.run_tuning(settings, dist, out, first, log=lambda _: None)
    second = _Interrupting()
    study = tune.run_tuning(settings, dist, out, second, log=lambda _: None)
    assert second.calls == 2  # trial 1 again (it never finished), then trial 2: trial 0 not repeated
    assert [t.number for t in study.trials] == [0, 1, 2]
    history, _ = _history(tuned)
    resumed = [(t["number"], t["cost"], t["point"]) for t in tune.completed_trials(study)]
    assert resumed == history  # exactly what the uninterrupted tuning did


@pytest.mark.parametrize("argv, message", [
    (["tune", "nosuch", "--budget", "40"], "invalid choice: 'nosuch'"),
    (["tune", "pid", "--budget", "40", "--distribution", "/nonexistent.yaml"], "cannot be read"),
    (["tune", "pid", "--budget", "0"], "--budget must be >= 1"),
    (["tune", "ab-abftsmc", "--budget", "40", "--range", "altitude_controller.ab.c2_initial=1:80"],
     "the range end 80 is refused"),
    (["tune", "pid", "--budget", "40", "--range", "altitude_controller.pid.nosuch=1:2"], "unknown dimension"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, dist_file, tmp_path, capsys):
    if "--distribution" not in argv:
        argv = [*argv, "--distribution", str(dist_file)]
    assert cli.main([*argv, "--out", str(tmp_path / "out"), "--in-process"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "out" / tune.JOURNAL).exists()


def test_every_space_is_valid_and_starts_at_the_shipped_values(dist_file):
    for scheme, space in tune.SPACES.items():
        args = cli.build_parser().parse_args(["tune", scheme, "--distribution", str(dist_file), *TINY])
        settings, _ = tune.settings_from_args(args)
        config = load_run_config("paper", scheme=scheme)
        start = tune.check_space(config, settings)
        assert len(start) == len(space) == len({d.name for d in space})


def test_batch_and_scalar_paths_score_a_member_alike(dist_file):
    dist = load_distribution(dist_file)
    base = load_run_config("paper", ["plant.duration_s=2.5"], scheme="proposed")
    pair = [m for m in range(10) if dist.trajectory_of(m).name == dist.trajectory_of(0).name][:2]
    configs = [with_layer(base, dist.member_layer(m)) for m in pair]  # one trajectory: one batch
    batched = fly_batch(configs)
    for config, b in zip(configs, batched):
        s = fly_scalar(config)
        assert s["status"] == b["status"] == "completed"
        # One batch of two against two scalar runs: NumPy's vector paths round differently for another
        # array length and the switching laws amplify it, most on the small attitude errors.
        for a in ("x", "y", "z", "psi"):  # what the objective scores
            assert b["rmse"][a] == pytest.approx(s["rmse"][a], rel=1e-5), a
        for group, key in [("rmse", "phi"), ("rmse", "theta"), *(("effort_rms", u) for u in s["effort_rms"]),
                           *(("chattering", u) for u in s["chattering"])]:
            assert b[group][key] == pytest.approx(s[group][key], rel=1e-3), (group, key)
        assert b["saturation_time_s"] == pytest.approx(s["saturation_time_s"])
        assert tune.member_cost(b) == pytest.approx(tune.member_cost(s), rel=1e-5)


HALVED_RATE_GAIN = """\
attitude_controller:
  ros__parameters:
    controller: pid
    pid: {rate_gain: [120.0, 120.0, 120.0]}
"""


def test_held_out_compare_flies_shipped_and_tuned_gains_and_updates_the_docs(dist_file, tmp_path, capsys):
    tuned_dir = tmp_path / "tuned"
    tuned_dir.mkdir()
    (tuned_dir / "pid.yaml").write_text(HALVED_RATE_GAIN)
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_text("# Results\n\nkept\n")
    argv = ["compare", "--distribution", str(dist_file), "--members", "2", "--schemes", "pid", "--tuned",
            str(tuned_dir), "--duration", "2.5", "--in-process", "--quiet", "--docs-dir", str(docs)]
    assert cli.main([*argv, "--out", str(tmp_path / "a"), "--update-docs"]) == 0
    report = json.loads((tmp_path / "a" / "held_out.json").read_text())
    shipped, tuned = report["summary"]["pid/shipped"], report["summary"]["pid/tuned"]
    assert shipped["members"] == tuned["members"] == 2
    assert shipped["rmse"] != tuned["rmse"]  # the tuned file's gains flew
    text = (docs / "results.md").read_text()
    assert text.startswith("# Results\n\nkept\n") and "| pid | distribution-tuned |" in text
    capsys.readouterr()
    assert cli.main([*argv, "--out", str(tmp_path / "b"), "--schemes", "proposed"]) == 2  # no proposed.yaml there
    assert "no tuned gains for proposed" in capsys.readouterr().err
    assert cli.main(["compare", "--members", "3", "--in-process"]) == 2
    assert "--members needs --distribution" in capsys.readouterr().err
