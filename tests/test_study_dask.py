"""The study engine on a real Dask cluster: a scheduler and two workers started here as separate processes
on localhost (own ports through a scheduler file; always stopped), a study through them compared with the
in-process path, and workers killed mid-study."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_bringup.distribution import load_distribution
from quad_bringup.graph_config import ParameterLayer
from quad_studies.member_study import fly_members, plan
from quad_studies.study import DaskEngine, InProcessEngine, Job, StudyError, sleep_probe

DASK = str(Path(sys.executable).parent / "dask")
DIST = """\
distribution:
  scenario: paper
  seed: 11
  disturbance: {amplitude: [1.0, 3.0], phase_rad: [0.0, 6.283185307179586]}
  mass_scale: [0.8, 1.2]
  initial_offset: {position_m: [-0.05, 0.05]}
  trajectories:
    - {name: paper}
    - {name: figure8, scenario: figure8, ranges: {lissajous.base_frequency_rad_s: [0.3, 0.6]}}
    - name: hop
      set: {trajectory.type: waypoints, waypoints: {time_s: [0.0, 2.0], x: [0.0, 0.0], y: [0.0, 0.0],
            z: [0.0, 0.1], psi: [0.0, 0.0]}}
"""


def _start(args, log: Path) -> subprocess.Popen:
    with log.open("w") as out:
        return subprocess.Popen([DASK, *args], stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        for sig, grace in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            try:
                os.killpg(process.pid, sig)
            except ProcessLookupError:
                break
            try:
                process.wait(grace)
                break
            except subprocess.TimeoutExpired:
                continue


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two workers (no nanny: a killed worker stays dead), on ports they choose."""
    scheduler_file = tmp_path / "scheduler.json"
    processes = [_start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                         "--scheduler-file", str(scheduler_file)], tmp_path / "scheduler.log")]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            assert processes[0].poll() is None, (tmp_path / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        workers = [_start(["worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
                           "--name", name], tmp_path / f"{name}.log") for name in ("w1", "w2")]
        processes += workers
        engine = DaskEngine(address, connect_timeout_s=30, no_worker_timeout_s=3)
        try:
            deadline = time.monotonic() + 60
            while engine.workers() < 2:
                assert all(p.poll() is None for p in workers), "a worker exited at start"
                assert time.monotonic() < deadline, "the workers did not connect"
                time.sleep(0.1)
            yield engine, workers
        finally:
            engine.close()
    finally:
        for process in reversed(processes):
            _stop(process)


def test_a_study_through_a_scheduler_and_two_worker_processes_equals_the_in_process_path(cluster, tmp_path):
    engine, _ = cluster
    path = tmp_path / "dist.yaml"
    path.write_text(DIST)
    dist = load_distribution(path)
    context, items = plan(dist, ["proposed", "pid"], list(range(3)), 2.2)  # past the 2 s settling window
    reference = InProcessEngine().map(fly_members, context, items, chunk_size=2)
    results = engine.map(fly_members, context, items, chunk_size=2)
    assert results == reference  # bit for bit: the same floats, keyed by (member, scheme)
    assert set(results) == {Job(m, s) for m in range(3) for s in ("proposed", "pid")}
    assert {dist.trajectory_of(m).name for m in range(3)} == {"paper", "figure8", "hop"}  # every trajectory flown
    assert all(r["status"] == "completed" for r in results.values())
    # a chunk that raises on a worker ends the study with an error naming it, and nothing is returned
    bad = [(Job(99, "proposed"), ParameterLayer("a bad layer", {"plant": {"duration_s": -1.0}}))]
    with pytest.raises(StudyError, match=r"chunk 0 \(member 99 of proposed\) failed: ParameterError: .*duration_s"):
        engine.map(fly_members, context, bad + items[:3], chunk_size=1)


def test_a_worker_killed_mid_study_is_replaced_and_the_last_one_ends_the_study(cluster):
    engine, workers = cluster
    items = [(Job(m, "probe"), m * m) for m in range(16)]
    expected = InProcessEngine().map(sleep_probe, {"seconds": 0.0}, items, chunk_size=1)
    killed = []

    def kill_one(done, total):
        if not killed and done >= 1:
            assert done < total  # mid-study: chunks still running or waiting
            os.killpg(workers[0].pid, signal.SIGKILL)
            killed.append(done)

    results = engine.map(sleep_probe, {"seconds": 0.3}, items, chunk_size=1, progress=kill_one)
    assert killed and workers[0].wait(10) == -signal.SIGKILL
    assert results == expected  # complete and right, the dead worker's chunks rerun on the other

    def kill_the_last(done, total):
        if done >= 1 and workers[1].poll() is None:
            os.killpg(workers[1].pid, signal.SIGKILL)

    started = time.monotonic()
    with pytest.raises(StudyError) as err:
        engine.map(sleep_probe, {"seconds": 0.3}, items, chunk_size=1, progress=kill_the_last)
    assert "no Dask worker left for 3 s; the study is incomplete" in str(err.value)
    assert "reports nothing" in str(err.value)
    assert time.monotonic() - started < 30
