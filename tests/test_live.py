"""``quad run --live`` and ``quad replay --live``: clients of the Foxglove WebSocket bridge (quad_viz.bridge)
get the values the bag records, and no client or bridge trouble touches the run.

One recorded run serves most tests: `quad run --live --live-port 0`, a Python client (quad_viz.client, the
``websockets`` package) that also sends garbage, and Foxglove's own JavaScript client (FoxgloveClient of
@foxglove/ws-protocol, tests/foxglove_client, run with node) connected while it flies.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from quad_common.schemas import message_definition, typestore
from quad_common.topics import BY_NAME, ODOM_OUTER, SCENE, SCENE_TRANSFORM
from quad_viz import layout
from quad_viz.client import BackgroundClient

pytestmark = pytest.mark.graph
REPO = Path(__file__).resolve().parents[1]
JS_CLIENT = REPO / "tests" / "foxglove_client"
DURATION = 3.0  # s of flight
RATE_HZ = 30.0  # the bridge's default: messages per topic and second of simulation time
WATCHED = (ODOM_OUTER.name, SCENE.name, SCENE_TRANSFORM.name, "/diagnostics")
_URL = re.compile(r"live: (ws://\S+)")


def _env() -> dict:
    env = dict(os.environ)
    venv = str(Path(sys.executable).parents[1])
    if venv not in env.get("AMENT_PREFIX_PATH", "").split(":"):  # package share dirs, as scripts/quad sets up
        env["AMENT_PREFIX_PATH"] = ":".join(p for p in (venv, env.get("AMENT_PREFIX_PATH")) if p)
    return env


class Quad:
    """A ``quad`` command in a process of its own; ``url`` once it printed ``live: ws://...``."""

    def __init__(self, *args: str):
        self.proc = subprocess.Popen([sys.executable, "-m", "quad_cli.cli", *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=_env())
        self.lines: list[str] = []
        self.url = None
        for line in self.proc.stdout:
            self.lines.append(line)
            found = _URL.search(line)
            if found:
                self.url = found.group(1)
                break
        assert self.url, f"no live URL: {''.join(self.lines)}{self.proc.stderr.read()}"

    def wait(self, timeout_s: float = 180.0) -> tuple[int, str, str]:
        try:
            out, err = self.proc.communicate(timeout=timeout_s)
        finally:
            self.kill()
        return self.proc.returncode, "".join(self.lines) + out, err

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # it stops its children itself
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _node() -> str | None:
    return shutil.which("node")


def _js_client(url: str, seconds: float, topics) -> subprocess.Popen:
    if not (JS_CLIENT / "node_modules" / "@foxglove" / "ws-protocol").is_dir():
        pytest.fail(f"node is here but {JS_CLIENT}/node_modules is not: install it with `make js-client` "
                    "(npm ci from the project's package-lock.json)")
    return subprocess.Popen(["node", str(JS_CLIENT / "client.mjs"), url, str(seconds), *topics],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _recorded(bag: Path, topics) -> dict[tuple[str, int], set[bytes]]:
    """(topic, log time) -> the recorded CDR bytes of every message with that stamp, read with the mcap
    reader (several nodes report on /diagnostics at one simulation time: the bridge forwards any of them)."""
    from mcap.reader import make_reader

    out: dict[tuple[str, int], set[bytes]] = {}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(topics=list(topics)):
            out.setdefault((channel.topic, message.log_time), set()).add(message.data)
    return out


def _plain(value, store=None):
    """A rosbags message as JSON-like data (what the JavaScript client prints): the fields of its definition
    (rosbags' classes also hold the constants as fields)."""
    store = store if store is not None else typestore()
    if dataclasses.is_dataclass(value):
        return {name: _plain(getattr(value, name), store) for name, _ in store.fielddefs[value.__msgtype__][1]}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v, store) for v in value]
    return value


def _difference(a, b, path="") -> str | None:
    """Where two JSON-like values first differ (None: equal)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{path}: keys {sorted(a.keys() ^ b.keys())}"
        return next((d for k in a if (d := _difference(a[k], b[k], f"{path}.{k}"))), None)
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: {len(a)} != {len(b)} elements"
        return next((d for i, (x, y) in enumerate(zip(a, b)) if (d := _difference(x, y, f"{path}[{i}]"))), None)
    return None if a == b else f"{path}: {a!r} != {b!r}"


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    """A recorded run with --live, a Python client (odometry, scene, transform, diagnostics; garbage first)
    and, where node is, the JavaScript client (odometry, scene, transform)."""
    runs = tmp_path_factory.mktemp("live")
    quad = Quad("run", "--duration", str(DURATION), "--runs-dir", str(runs), "--run-id", "r", "--quiet",
                "--live", "--live-port", "0")
    python = BackgroundClient(quad.url, WATCHED, garbage=True).start()
    js = _js_client(quad.url, 120.0, WATCHED[:3]) if _node() else None
    code, out, err = quad.wait()
    session = python.stop()
    js_out = js.communicate(timeout=60) if js is not None else None
    return {"run": runs / "r", "code": code, "out": out, "err": err, "python": session, "js": js_out,
            "url": quad.url}


def test_a_live_run_completes_and_loses_nothing(live_run):
    run = live_run["run"]
    assert live_run["code"] == 0, live_run["out"] + live_run["err"]
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["exit_status"] == "completed" and metrics["messages_lost"] == 0
    live = json.loads((run / "live.json").read_text())
    assert live["url"] == live_run["url"] and live["returncode"] == 0
    assert live["clients"] == (2 if _node() else 1)
    assert live["forwarded"][SCENE.name] > 0 and live["undecodable"] == {}
    assert re.match(r"ws://127\.0\.0\.1:\d+$", live["url"])  # loopback unless --network


def test_the_python_client_gets_the_bags_bytes_and_decodes_them_with_the_advertised_schema(live_run):
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    from quad_recording.bag import read_messages

    session = live_run["python"]
    assert session.error is None, session.error
    assert session.subprotocol == "foxglove.sdk.v1" and session.server_info["name"] == "quad"
    assert "time" in session.server_info["capabilities"] and session.times > 0
    assert set(session.channels) == set(BY_NAME)  # every topic of the table, and nothing else
    recorded = _recorded(live_run["run"] / "bag", WATCHED)
    decoded = {(t, log): m for t, log, m in read_messages(live_run["run"] / "bag", list(WATCHED))}
    for topic in WATCHED:
        channel = session.channels[topic]
        assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
        assert channel["schemaName"] == BY_NAME[topic].type_name
        assert channel["schema"] == message_definition(BY_NAME[topic].type_name)
        decoder = DecoderFactory().decoder_for("cdr", Schema(id=1, name=channel["schemaName"], encoding="ros2msg",
                                                             data=channel["schema"].encode()))
        got = session.of(topic)
        assert got, f"nothing on {topic}"
        for m in got:
            assert m.data in recorded[(topic, m.log_time_ns)], (topic, m.log_time_ns)  # the recorded bytes
            value = decoder(m.data)
            bag = decoded[(topic, m.log_time_ns)]
            if topic == ODOM_OUTER.name:
                assert value.pose.pose.position.x == bag.pose.pose.position.x
                assert value.twist.twist.angular.z == bag.twist.twist.angular.z
            elif topic == SCENE.name:
                assert [(k.ns, k.id, [(p.x, p.y, p.z) for p in k.points]) for k in value.markers] == \
                    [(k.ns, k.id, [(p.x, p.y, p.z) for p in k.points]) for k in bag.markers]
            elif topic == SCENE_TRANSFORM.name:
                assert value.transform.rotation.w == bag.transform.rotation.w
    # Throttled by stamps: at most one message per 1/RATE_HZ slot of simulation time, and most of the run.
    stamps = [m.log_time_ns for m in session.of(ODOM_OUTER.name)]
    slots = [int(s * 1e-9 * RATE_HZ + 1e-9) for s in stamps]
    assert slots == sorted(set(slots)) and len(stamps) > 0.5 * DURATION * RATE_HZ


def test_garbage_and_unknown_channels_are_refused_and_change_nothing(live_run):
    """The Python client sent undecodable text and binary frames, an unknown op and a subscription to a
    channel that does not exist, first thing: each got a status, the connection and the run went on."""
    messages = [s["message"] for s in live_run["python"].statuses]
    assert any("Unknown channel ID: 987654" in m for m in messages), messages
    assert any("Unknown binary opcode" in m for m in messages), messages
    assert sum("Invalid message" in m for m in messages) >= 3, messages
    assert all(s["level"] == 2 for s in live_run["python"].statuses)  # errors, reported to the sender
    assert len(live_run["python"].of(SCENE.name)) > 0.5 * DURATION * RATE_HZ  # served all the same


@pytest.mark.skipif(_node() is None, reason="node is not installed: Foxglove's JavaScript client cannot run")
def test_foxglove_javascript_client_decodes_the_bags_values(live_run):
    from quad_recording.bag import read_messages

    out, err = live_run["js"]
    lines = [json.loads(line) for line in out.splitlines()]
    summary = lines.pop()
    assert summary["done"] and summary["subprotocol"] == "foxglove.sdk.v1", (summary, err)
    decoded = {(t, log): _plain(m) for t, log, m in read_messages(live_run["run"] / "bag", list(WATCHED[:3]))}
    seen = {t: 0 for t in WATCHED[:3]}
    for line in lines:
        key = (line["topic"], int(line["logTime"]))
        assert _difference(line["message"], decoded[key]) is None, key  # every field, exactly
        seen[line["topic"]] += 1
    assert all(n > 0.5 * DURATION * RATE_HZ for n in seen.values()), seen


def test_the_bag_holds_the_scene_and_every_scene_message_decodes(live_run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = live_run["run"] / "bag"
    counts = {SCENE.name: 0, SCENE_TRANSFORM.name: 0}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        for _s, channel, message, value in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=list(counts)):
            counts[channel.topic] += 1
            stamps = [m.header.stamp for m in value.markers] if channel.topic == SCENE.name else [value.header.stamp]
            assert all(s.sec * 1_000_000_000 + s.nanosec == message.log_time for s in stamps)
            if channel.topic == SCENE.name:
                assert len(value.markers) == 11
                assert {m.header.frame_id for m in value.markers} == {"world", "base_link"}
    frames = int(DURATION * RATE_HZ) + 1  # 30 Hz of simulation time, t = 0 included
    assert counts == {SCENE.name: frames, SCENE_TRANSFORM.name: frames}


def test_the_scene_draws_the_recorded_pose_and_reference(live_run):
    """The transform is the odometry of its tick; the reference point, and every point of the path ahead,
    is the reference the reference node published for that time (point 0, bit for bit: the same function
    with the same values)."""
    from quad_recording.bag import read_messages

    bag = live_run["run"] / "bag"
    wanted = [SCENE.name, SCENE_TRANSFORM.name, ODOM_OUTER.name, "/quad/reference"]
    by_topic: dict[str, dict[int, object]] = {t: {} for t in wanted}
    for topic, log, msg in read_messages(bag, wanted):
        by_topic[topic][log] = msg

    def reference_at(ns):
        t = by_topic["/quad/reference"][ns].points[0].transforms[0].translation
        return (t.x, t.y, t.z)

    checked_ahead = 0
    for ns, scene in by_topic[SCENE.name].items():
        transform, odom = by_topic[SCENE_TRANSFORM.name][ns].transform, by_topic[ODOM_OUTER.name][ns].pose.pose
        assert (transform.translation.x, transform.translation.y, transform.translation.z) == (
            odom.position.x, odom.position.y, odom.position.z)
        assert transform.rotation.w == odom.orientation.w and transform.rotation.z == odom.orientation.z
        markers = {(m.ns, m.id): m for m in scene.markers}
        point = markers[("reference", 0)].pose.position
        assert (point.x, point.y, point.z) == reference_at(ns)
        for p in markers[("reference_ahead", 0)].points[1:]:
            later = [t for t in by_topic["/quad/reference"] if t > ns]
            match = [t for t in later if (p.x, p.y, p.z) == reference_at(t)]
            if later and later[-1] >= ns + 3_000_000_000:  # the run still goes on that far ahead
                assert match, (ns, p)
            checked_ahead += bool(match)
    assert checked_ahead > 100


def test_the_layouts_plots_read_numbers_from_the_bag(live_run):
    """Each plotted path of the shipped layout evaluates to a number on a recorded message (the rotor
    speeds included)."""
    from quad_recording.bag import read_messages

    types = layout.topic_types()
    last = {t: m for t, _log, m in read_messages(live_run["run"] / "bag", [t for t in types if t in BY_NAME])}
    for panel in layout.layout()["configById"].values():
        for series in panel.get("paths", []):
            topic, _, path = series["value"].partition(".")
            value = last[topic]
            for step in path.split("."):
                if step == "@rpy":
                    q = value
                    value = {"yaw": np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2))}
                    continue
                name, _, index = step.partition("[")
                value = value[name] if isinstance(value, dict) else getattr(value, name)
                if index:
                    value = value[int(index[:-1])]
            assert np.isfinite(float(value)), series["value"]


def test_a_port_in_use_is_refused_before_anything_starts(tmp_path, capsys):
    from quad_cli import cli

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        code = cli.main(["run", "--duration", "1", "--runs-dir", str(tmp_path), "--quiet", "--live",
                         "--live-port", str(port)])
    err = capsys.readouterr().err
    assert code == 2 and f"cannot listen on 127.0.0.1:{port}" in err and "--live-port 0" in err
    assert not any(tmp_path.iterdir())  # no run directory: nothing started
    assert cli.main(["run", "--in-process", "--live", "--runs-dir", str(tmp_path)]) == 2
    assert "--in-process has none" in capsys.readouterr().err


def test_a_dead_bridge_and_a_departed_client_leave_the_run_alone(tmp_path):
    """A client subscribes and leaves mid-run, then the bridge is killed (SIGKILL): the run completes and
    loses nothing (its readers were best-effort; nothing waited for them)."""
    quad = Quad("run", "--duration", "4", "--runs-dir", str(tmp_path), "--run-id", "k", "--quiet", "--live",
                "--live-port", "0")
    client = BackgroundClient(quad.url, (ODOM_OUTER.name, SCENE.name)).start()
    deadline = time.monotonic() + 60
    while len(client.session.messages) < 10 and time.monotonic() < deadline:
        time.sleep(0.05)
    session = client.stop()
    assert len(session.messages) >= 10, session.error
    pid = json.loads((tmp_path / "k" / "live.json").read_text())["pid"]
    os.kill(pid, signal.SIGKILL)
    code, out, err = quad.wait()
    metrics = json.loads((tmp_path / "k" / "metrics.json").read_text())
    assert code == 0 and metrics["exit_status"] == "completed" and metrics["messages_lost"] == 0, out + err
    assert metrics["end_time_s"] == 4.0 and "deaths" in metrics and metrics["deaths"] == []
    live = json.loads((tmp_path / "k" / "live.json").read_text())
    assert live["returncode"] == -signal.SIGKILL and "error" in live  # it died before its summary


def test_a_composed_run_serves_live_too(tmp_path):
    quad = Quad("run", "--compose", "--duration", "2", "--runs-dir", str(tmp_path), "--run-id", "c", "--quiet",
                "--live", "--live-port", "0")
    client = BackgroundClient(quad.url, (SCENE.name,)).start()
    code, out, err = quad.wait()
    session = client.stop()
    metrics = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert code == 0 and metrics["exit_status"] == "completed" and metrics["messages_lost"] == 0, out + err
    recorded = _recorded(tmp_path / "c" / "bag", (SCENE.name,))
    got = session.of(SCENE.name)
    assert len(got) > 0.5 * 2 * RATE_HZ and all(m.data in recorded[(m.topic, m.log_time_ns)] for m in got)
    assert json.loads((tmp_path / "c" / "live.json").read_text())["forwarded"][SCENE.name] == len(got)


def test_a_replay_serves_the_recorded_run(live_run, tmp_path):
    from quad_bringup.dds import allocate_domain_id

    with allocate_domain_id() as lease:
        replay = Quad("replay", str(live_run["run"]), "--loop", "--rate", "2", "--domain-id", str(int(lease)),
                      "--disable-keyboard-controls", "--live", "--live-port", "0")
        client = BackgroundClient(replay.url, (SCENE.name, ODOM_OUTER.name)).start()
        deadline = time.monotonic() + 60
        while len(client.session.of(SCENE.name)) < 40 and time.monotonic() < deadline:
            time.sleep(0.05)
        session = client.stop()
        replay.kill()  # SIGINT: the replay stops its bridge on the way out
    recorded = _recorded(live_run["run"] / "bag", (SCENE.name, ODOM_OUTER.name))
    got = session.of(SCENE.name) + session.of(ODOM_OUTER.name)
    assert len(session.of(SCENE.name)) >= 40, (session.error, replay.proc.stderr.read())
    assert all(m.data in recorded[(m.topic, m.log_time_ns)] for m in got)  # the bag's bytes, its stamps
    assert replay.proc.returncode is not None
