"""``--live`` without a graph: option checks, the port check, the bridge's log lines (quad_bringup.live), and the
scene node's parameters in the run configuration (it borrows the reference's)."""

from __future__ import annotations

import argparse
import socket

import pytest

from quad_bringup import live
from quad_bringup.graph_config import load_run_config
from quad_common.params import ParameterError


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    parser.add_argument("--network", action="store_true")
    live.add_live_options(parser)
    return parser.parse_args(list(argv))


def test_no_live_no_settings():
    assert live.settings_from_args(_args(), hold=True) is None


def test_settings_follow_the_options():
    settings = live.settings_from_args(_args("--live", "--live-port", "0", "--live-rate", "12.5"), hold=True)
    assert settings == live.LiveSettings("127.0.0.1", 0, 12.5, True)
    assert live.settings_from_args(_args("--live", "--live-port", "0", "--network"), hold=False).address == "0.0.0.0"
    assert settings.ros_args() == ["-p", "address:=127.0.0.1", "-p", "port:=0", "-p", "rate_hz:=12.5",
                                   "-p", "hold:=true"]
    before, after = live.container_args(settings)
    assert before == ["--live"] and after[1] == "live_bridge:address:=127.0.0.1"


def test_the_cli_defaults_are_the_hand_start_files():
    """config/live_bridge.yaml (for a bridge started by hand) says what the options default to."""
    import yaml

    from quad_bringup.graph_config import CONFIG_DIR

    values = yaml.safe_load((CONFIG_DIR / "live_bridge.yaml").read_text())["live_bridge"]["ros__parameters"]
    assert values == {"address": live.LOCALHOST, "port": live.DEFAULT_PORT, "rate_hz": live.DEFAULT_RATE_HZ,
                      "hold": False}


@pytest.mark.parametrize("argv", [("--live-port", "70000"), ("--live-port", "-1"), ("--live-rate", "0"),
                                  ("--live-rate", "nan"), ("--live-rate", "inf")])
def test_bad_options_are_refused(argv):
    with pytest.raises(ParameterError, match=argv[0]):
        live.settings_from_args(_args("--live", *argv), hold=True)


def test_a_port_in_use_is_refused():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        with pytest.raises(ParameterError, match=f"cannot listen on 127.0.0.1:{port}"):
            live.check_port("127.0.0.1", port)
    live.check_port("127.0.0.1", port)  # free again
    with pytest.raises(ParameterError, match="cannot listen on 192.0.2.1"):  # not this machine's address
        live.check_port("192.0.2.1", 8765)


def test_the_bridges_log_lines(tmp_path):
    log = tmp_path / "live_bridge.log"
    log.write_text("[INFO] [1.0] [live_bridge]: live: listening on ws://127.0.0.1:40001 (holding ...)\n")
    assert live.wait_listening(log, alive=lambda: True, timeout_s=1) == "ws://127.0.0.1:40001"
    assert live.read_summary(log) is None
    log.write_text(log.read_text() + '[INFO] [2.0] [live_bridge]: live: summary {"clients": 1, "forwarded": {}}\n')
    assert live.read_summary(log) == {"clients": 1, "forwarded": {}}
    silent = tmp_path / "silent.log"
    silent.write_text("Traceback ...\nRuntimeError: boom\n")
    with pytest.raises(RuntimeError, match="exited.*boom"):
        live.wait_listening(silent, alive=lambda: False, timeout_s=1)
    with pytest.raises(RuntimeError, match="did not listen within"):
        live.wait_listening(silent, alive=lambda: True, timeout_s=0.1)


def test_the_scene_borrows_the_references_values():
    config = load_run_config("paper", ["reference.x.step_values=[0.5, 0.6, 0.7]"])
    scene, reference = config.node("scene"), config.node("reference")
    assert scene["x.step_values"] == reference["x.step_values"] == [0.5, 0.6, 0.7]
    assert all(scene[name] == reference[name] for name in reference if not name.startswith(("graph.", "model.")))
    assert scene["rate_hz"] == 30.0 and scene["ahead_s"] == 3.0


@pytest.mark.parametrize("override, match", [("scene.rate_hz=0", "rate_hz"), ("scene.trail_s=-1", "trail_s"),
                                             ("scene.ahead_step_s=0", "ahead_step_s"),
                                             ("scene.x.step_values=[1.0]", "not a parameter of this node")])
def test_scene_parameters_are_validated_before_anything_starts(override, match):
    with pytest.raises(ParameterError, match=match):
        load_run_config("paper", [override])
