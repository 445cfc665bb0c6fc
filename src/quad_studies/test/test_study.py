"""The study engine without a cluster: chunking, the in-process path, result checks, an unreachable
scheduler, and the ``quad study run`` command (in-process and on a LocalCluster)."""

from __future__ import annotations

import json
import socket
import time

import pytest

from quad_cli import cli
from quad_studies.study import (
    DaskEngine,
    InProcessEngine,
    Job,
    StudyError,
    default_chunk_size,
    make_chunks,
    sleep_probe,
)

DIST = """\
distribution:
  scenario: paper
  seed: 5
  mass_scale: [0.9, 1.1]
  trajectories:
    - {name: paper}
    - {name: figure8, scenario: figure8}
"""


@pytest.fixture
def dist_file(tmp_path):
    path = tmp_path / "dist.yaml"
    path.write_text(DIST)
    return path


def test_chunks_keep_the_order_one_variant_each_and_every_job_once():
    items = [(Job(m, v), None) for v in ("a", "b") for m in range(5)]
    chunks = make_chunks(items, 2)
    assert [len(c) for c in chunks] == [2, 2, 1, 2, 2, 1]
    assert all(len({job.variant for job, _ in c}) == 1 for c in chunks)
    assert [item for c in chunks for item in c] == items
    assert [default_chunk_size(n) for n in (1, 16, 17, 100, 10_000)] == [1, 1, 2, 7, 8]
    with pytest.raises(ValueError, match="twice"):
        make_chunks(items + items[:1])
    with pytest.raises(ValueError, match="chunk_size must be >= 1"):
        make_chunks(items, 0)


def test_results_do_not_depend_on_the_chunking():
    items = [(Job(m, "p"), m * 3) for m in range(7)]
    one = InProcessEngine().map(sleep_probe, {}, items, 1)
    assert one == InProcessEngine().map(sleep_probe, {}, items, 3) == {Job(m, "p"): (m, "p", m * 3) for m in range(7)}


def _wrong_keys(context, chunk):
    return {Job(99, "x"): None}


def test_an_evaluation_that_answers_for_other_jobs_is_an_error():
    with pytest.raises(StudyError, match="expected exactly the chunk's jobs"):
        InProcessEngine().map(_wrong_keys, {}, [(Job(0, "p"), None)])


def test_an_unreachable_scheduler_is_a_clear_error_within_the_timeout():
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    started = time.monotonic()
    with pytest.raises(StudyError, match=f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port} within 2 s"):
        DaskEngine(f"tcp://127.0.0.1:{port}", connect_timeout_s=2)
    assert time.monotonic() - started < 15


def test_quad_study_run_in_process_and_on_a_local_cluster_agree(dist_file, tmp_path, capsys):
    args = ["study", "run", str(dist_file), "--scheme", "proposed", "--members", "3", "--duration", "2.2", "--quiet"]
    assert cli.main([*args, "--in-process", "--json", str(tmp_path / "a.json")]) == 0
    out = capsys.readouterr().out
    assert "| proposed | 3/3 (100 %) | - |" in out and "x p95" in out
    assert cli.main([*args, "--workers", "2", "--chunk", "1", "--json", str(tmp_path / "b.json")]) == 0
    assert "LocalCluster (2 workers)" in capsys.readouterr().out
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("a.json", "b.json"))
    assert a["results"] == b["results"] and a["summary"] == b["summary"]
    assert set(a["results"]) == {"proposed/0", "proposed/1", "proposed/2"}


def test_quad_study_run_refuses_bad_input_before_anything_runs(dist_file, capsys):
    base = ["study", "run", str(dist_file), "--scheme", "pid", "--in-process", "--quiet"]
    assert cli.main([*base, "--members", "0"]) == 2
    assert cli.main([*base, "--members", "2", "--duration", "-1"]) == 2
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert cli.main(["study", "run", str(dist_file), "--scheme", "pid", "--members", "1", "--quiet",
                     "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "1"]) == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
