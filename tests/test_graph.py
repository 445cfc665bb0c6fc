"""The real graph over DDS: one process per node, lockstep, recorded; checked against the oracle."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_bringup.dds import allocate_domain_id, graph_environment
from quad_bringup.graph_config import load_run_config
from quad_bringup.simulator import simulate
from quad_cli import cli
from quad_common.params import dump_parameter_file
from quad_common.shared_params import timing_from_params
from quad_recording.bag_signals import signal_log

pytestmark = pytest.mark.graph
DURATION = 0.6  # s: 300 ticks at 500 Hz, 60 outer ticks


@pytest.fixture(scope="module")
def graph_run(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    code = cli.main(["run", "--duration", str(DURATION), "--runs-dir", str(runs), "--run-id", "g", "--quiet"])
    return code, runs / "g"


def test_run_completes_and_loses_no_message(graph_run):
    code, run_dir = graph_run
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert code == 0, metrics
    assert metrics["exit_status"] == "completed"
    assert metrics["ticks"] == round(DURATION * 500)
    assert metrics["messages_lost"] == 0
    for topic, n in metrics["messages"].items():
        if topic == "/quad/ground_truth":  # only with sensor noise
            assert n["published"] == n["recorded"] == 0
        else:
            assert n["published"] == n["recorded"] > 0, topic
    # Every node wrote its exit summary; params.yaml holds every node's effective parameters.
    assert {p.stem for p in (run_dir / "nodes").glob("*.json")} >= {
        "plant", "reference", "altitude_controller", "position_controller", "disturbance_observer",
        "attitude_controller"}
    params = yaml.safe_load((run_dir / "params.yaml").read_text())
    assert params["attitude_controller"]["ros__parameters"]["nftsmc"]["rho"] == [5.0, 5.0, 8.0]


def test_lockstep_graph_reproduces_the_oracle_bit_for_bit(graph_run):
    _, run_dir = graph_run
    config = load_run_config("paper", [f"plant.duration_s={DURATION}"])
    oracle = simulate(config).log
    recorded = signal_log(run_dir / "bag", timing_from_params(config.node("plant")), 0.25,
                          ticks=round(DURATION * 500))
    assert recorded["t"].size == oracle["t"].size == round(DURATION * 500)
    for name, values in oracle.items():
        assert np.array_equal(recorded[name], values), (name, np.max(np.abs(recorded[name] - values)))


def test_bag_opens_with_independent_readers(graph_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    _, run_dir = graph_run
    bag = run_dir / "bag"
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    mcap_file = bag / meta["relative_file_paths"][0]
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())
        stamps = [(m.log_time, d.header.stamp.sec * 10**9 + d.header.stamp.nanosec)
                  for _, _, m, d in reader.iter_decoded_messages(topics=["/quad/odom"])]
    assert stamps and all(log == stamp for log, stamp in stamps)  # log time = simulation time
    with AnyReader([bag]) as any_reader:
        counts = {c.topic: c.msgcount for c in any_reader.connections}
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert counts == {t: n["recorded"] for t, n in metrics["messages"].items()}


def test_inconsistent_parameters_fail_before_anything_starts(tmp_path, capsys):
    code = cli.main(["run", "--runs-dir", str(tmp_path), "--quiet",
                     "--set", "attitude_controller.nftsmc.exponent_r=2.5"])
    err = capsys.readouterr().err
    assert code == 2
    assert "attitude_controller" in err and "nftsmc.exponent_r" in err and "2.0" in err
    assert list(tmp_path.iterdir()) == []  # no run directory, no process


def test_a_missing_command_ends_the_plant_with_a_named_timeout(tmp_path):
    """The plant alone: it starts (nobody else in graph.nodes), waits for the tick-0 wrench that never
    comes, and ends within its deadline naming the topic, instead of hanging."""
    config = load_run_config("paper", ["/**.graph.input_timeout_s=0.5", "/**.graph.nodes=[plant]",
                                       f"/**.graph.summary_dir={tmp_path}"])
    params = tmp_path / "params.yaml"
    params.write_text(dump_parameter_file({"/**": {"use_sim_time": True}, "plant": config.node("plant")}))
    with allocate_domain_id() as lease:
        env = {**__import__("os").environ, **graph_environment(int(lease))}
        proc = subprocess.run([sys.executable, "-m", "quad_plant.plant_node", "--ros-args", "--params-file",
                               str(params)], env=env, capture_output=True, text=True, timeout=60)
    summary = json.loads((Path(tmp_path) / "plant.json").read_text())
    assert proc.returncode == 4, proc.stderr
    assert summary["status"] == "input_timeout"
    assert "/quad/cmd/wrench" in summary["detail"] and "tick 0" in summary["detail"]


def test_realtime_mode_flies_without_lockstep(tmp_path):
    """Wall-clock paced, nobody waits: the run still completes, is recorded whole, and tracks. At 250/50 Hz
    (the study's slowest supported pair), so that seven processes keep up on a loaded 2-core machine: at
    500 Hz a real-time graph falls behind the wall clock there and flies on stale commands. Under SCHED_FIFO
    where the machine allows it, as a real-time deployment runs (the fault suite's real-time faults too):
    at SCHED_OTHER on a busy machine (this session's other work beside it) it ended tilt_limit in 3 of 9 runs."""
    from quad_bringup.faults.harness import realtime_scheduling

    code = cli.main(["run", "--realtime", "--duration", "2.5", "--runs-dir", str(tmp_path), "--run-id", "rt",
                     "--quiet", "--set", "/**.timing.outer_rate_hz=50", "--set", "/**.timing.inner_rate_hz=250",
                     *realtime_scheduling()])
    metrics = json.loads((tmp_path / "rt" / "metrics.json").read_text())
    assert code == 0 and metrics["exit_status"] == "completed", metrics.get("detail")
    assert metrics["messages_lost"] == 0
    # Paced by the wall clock: never faster than real time (a lockstep run here is not bound by it).
    assert metrics["real_time_factor"] < 1.05
    # It tracked: the verdict (graph.tracking.*) found no axis beyond its bound. (A fixed 0.1 m bound
    # failed at 0.14 m with the load average at 12: real time on a starved machine flies on late commands.)
    assert metrics["tracking_verdict"] is None


def test_ctrl_c_stops_every_process_and_leaves_a_valid_bag(tmp_path):
    import os
    import signal
    import time

    from rosbags.highlevel import AnyReader

    proc = subprocess.Popen([sys.executable, "-m", "quad_cli.cli", "run", "--duration", "60", "--runs-dir",
                             str(tmp_path), "--run-id", "int"], stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, env={**os.environ})
    run_dir = tmp_path / "int"
    try:
        plant_log = run_dir / "logs" / "plant.log"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (plant_log.exists() and "progress" in plant_log.read_text()):
            time.sleep(0.2)  # until the plant is ticking
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert proc.returncode == 3 and metrics["exit_status"] == "interrupted", err
    assert all(code is not None for code in metrics["exit_codes"].values())  # every child was reaped
    with AnyReader([run_dir / "bag"]) as reader:
        odom = sum(c.msgcount for c in reader.connections if c.topic == "/quad/odom")
    assert odom > 0 and metrics["messages_lost"] == 0


def test_a_node_that_fails_to_start_ends_the_run_with_its_name(tmp_path, monkeypatch, capsys):
    from quad_bringup import graph_run

    monkeypatch.setitem(graph_run.MODULES, "attitude_controller", "quad_attitude_ctrl.no_such_node")
    code = cli.main(["run", "--duration", "1", "--runs-dir", str(tmp_path), "--run-id", "bad", "--quiet"])
    metrics = json.loads((tmp_path / "bad" / "metrics.json").read_text())
    assert code == 3
    assert metrics["exit_status"] == "node_exited:attitude_controller"
    assert "No module named" in metrics["detail"]
    assert all(c is not None for c in metrics["exit_codes"].values())


def test_two_graphs_at_once_stay_isolated_and_both_match_the_oracle(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    duration = 0.4
    with ThreadPoolExecutor(2) as pool:
        codes = list(pool.map(lambda rid: cli.main(["run", "--duration", str(duration), "--runs-dir", str(tmp_path),
                                                    "--run-id", rid, "--quiet"]), ["a", "b"]))
    assert codes == [0, 0]
    config = load_run_config("paper", [f"plant.duration_s={duration}"])
    oracle = simulate(config).log
    ticks = round(duration * 500)
    for rid in ("a", "b"):
        metrics = json.loads((tmp_path / rid / "metrics.json").read_text())
        # Each bag holds exactly its own run: one publisher's worth of every message, nothing foreign.
        assert metrics["messages"]["/quad/odom"] == {"published": ticks + 1, "recorded": ticks + 1}
        log = signal_log(tmp_path / rid / "bag", timing_from_params(config.node("plant")), 0.25, ticks=ticks)
        assert all(np.array_equal(log[k], v) for k, v in oracle.items())


def test_noise_motor_lag_telemetry_and_the_verdict_over_dds(tmp_path):
    """One short graph run with everything this branch adds switched on: sensor noise and bias on the
    odometry and the IMU, lagging rotors with the observer reading the rotor telemetry, and a tracking
    bound the run cannot keep. It must still equal the oracle bit for bit (the noise is keyed by tick and
    channel, not drawn from a stream), record the truth and the telemetry, and end tracking_lost (exit 3)."""
    from rosbags.highlevel import AnyReader

    duration = 0.6
    overrides = ["plant.noise.seed=3", "plant.noise.odometry.position_std_m=[0.002, 0.002, 0.002]",
                 "plant.noise.odometry.rate_std_rad_s=[0.002, 0.002, 0.002]",
                 "plant.noise.odometry.attitude_bias_rad=[0.001, 0.0, 0.0]",
                 "plant.noise.imu.linear_acceleration_std_m_s2=[0.05, 0.05, 0.05]",
                 "plant.rotor.time_constant_s=0.02", "disturbance_observer.torque_source=telemetry",
                 "/**.graph.tracking.settle_s=0.3", "/**.graph.tracking.max_attitude_error_rad=[0.3, 0.3, 0.0001]"]
    args = ["run", "--duration", str(duration), "--runs-dir", str(tmp_path), "--run-id", "all", "--quiet"]
    code = cli.main(args + [a for o in overrides for a in ("--set", o)])
    run_dir = tmp_path / "all"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    ticks = round(duration * 500)
    assert code == 3 and metrics["exit_status"] == "tracking_lost", metrics.get("detail")
    assert metrics["tracking_verdict"]["axis"] == "psi" and metrics["tracking_verdict"]["time_s"] >= 0.3
    assert metrics["messages_lost"] == 0
    for topic in ("/quad/ground_truth", "/quad/rotor_speeds"):
        assert metrics["messages"][topic] == {"published": ticks + 1, "recorded": ticks + 1}
    config = load_run_config("paper", [f"plant.duration_s={duration}", *overrides])
    oracle = simulate(config).log
    recorded = signal_log(run_dir / "bag", timing_from_params(config.node("plant")), 0.25, ticks=ticks)
    for name, values in oracle.items():
        assert np.array_equal(recorded[name], values), (name, np.max(np.abs(recorded[name] - values)))
    with AnyReader([run_dir / "bag"]) as reader:
        chosen = [c for c in reader.connections if c.topic in ("/quad/odom", "/quad/ground_truth",
                                                               "/quad/rotor_speeds")]
        first = {}
        for connection, _, raw in reader.messages(connections=chosen):
            first.setdefault(connection.topic, reader.deserialize(raw, connection.msgtype))
    odom, truth, rotors = first["/quad/odom"], first["/quad/ground_truth"], first["/quad/rotor_speeds"]
    assert odom.pose.covariance[0] == pytest.approx(4e-6) and odom.twist.covariance[35] == pytest.approx(4e-6)
    assert truth.pose.covariance[0] == 0.0 and odom.pose.pose.position.x != truth.pose.pose.position.x
    assert list(rotors.name) == ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
    hover = (0.486 * 9.81 / (4 * 2.9842e-5)) ** 0.5
    assert rotors.velocity.tolist() == pytest.approx([hover] * 4, rel=1e-12)  # lagging rotors start at hover
