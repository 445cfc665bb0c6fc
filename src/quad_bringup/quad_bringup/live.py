"""``--live``: the live Foxglove bridge (quad_viz.bridge) beside a graph run (``quad run``) or a replay.

* **Before anything starts** the port is checked (a port in use is a clear error, exit code 2); port 0 lets
  the bridge pick a free one, and the URL it listens on is printed once it is up (``live: ws://...``).
* **One process per run, outside the graph's supervision**: the bridge runs in a process group of its own, so
  its exit never ends or stops the run (quad_bringup.graph_run supervises only the graph's nodes). In a
  composed run (``--compose``) it is a component of the container instead (``--live`` to the container).
* **The start-up handshake is the graph's alone**: started with ``hold``, the bridge subscribes to nothing
  until released, once the plant has started (SIGUSR1 here; the container releases its own).
* ``runs/<id>/live.json``: the bridge's summary (its URL, the clients it saw, what it forwarded per topic).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from quad_common.params import ParameterError

DEFAULT_PORT = 8765
DEFAULT_RATE_HZ = 30.0
LOCALHOST, ANY_ADDRESS = "127.0.0.1", "0.0.0.0"
PROCESS = "live_bridge"
_LISTENING = re.compile(r"live: listening on (ws://\S+)")
_SUMMARY = re.compile(r"live: summary (\{.*\})\s*$")


class LiveError(ValueError):
    """The live bridge did not come up (its process exited: a port taken since the check, say)."""


def add_live_options(parser) -> None:
    """``--live``, ``--live-port``, ``--live-rate`` on a command's parser."""
    parser.add_argument("--live", action="store_true",
                        help="serve the topics over the Foxglove WebSocket protocol while running (quad_viz.bridge)")
    parser.add_argument("--live-port", type=int, default=DEFAULT_PORT, metavar="N",
                        help=f"port of the --live server (default {DEFAULT_PORT}; 0: any free port, printed)")
    parser.add_argument("--live-rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ",
                        help=f"--live: messages per topic and second of simulation time (default {DEFAULT_RATE_HZ:g}; "
                             "/diagnostics: all)")


@dataclass(frozen=True)
class LiveSettings:
    address: str
    port: int
    rate_hz: float
    hold: bool

    def ros_args(self, prefix: str = "") -> list[str]:
        """``-p`` arguments of the bridge's parameters (``prefix`` ``live_bridge:`` in a shared process)."""
        values = {"address": self.address, "port": self.port, "rate_hz": float(self.rate_hz),
                  "hold": "true" if self.hold else "false"}
        return [a for name, value in values.items() for a in ("-p", f"{prefix}{name}:={value}")]


def check_port(address: str, port: int) -> None:
    """Raise ParameterError if ``address:port`` cannot be listened on now (in use, or not an address)."""
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server does: TIME_WAIT is no obstacle
        try:
            probe.bind((address, port))
            probe.listen(1)
        except OSError as err:
            raise ParameterError("--live-port", f"cannot listen on {address}:{port}: {err.strerror}; choose another "
                                 "port, or --live-port 0 for any free one", source="the command line") from None


def settings_from_args(args, *, hold: bool) -> LiveSettings | None:
    """The bridge's settings of a command's ``--live`` options (None without ``--live``), port checked."""
    if not getattr(args, "live", False):
        return None
    if not 0 <= args.live_port <= 65535:
        raise ParameterError("--live-port", f"must be a TCP port in [0, 65535], got {args.live_port}",
                             source="the command line")
    if not (args.live_rate > 0 and args.live_rate < float("inf")):
        raise ParameterError("--live-rate", f"must be a positive number, got {args.live_rate}",
                             source="the command line")
    settings = LiveSettings(ANY_ADDRESS if getattr(args, "network", False) else LOCALHOST, args.live_port,
                            args.live_rate, hold)
    check_port(settings.address, settings.port)
    return settings


def container_args(settings: LiveSettings) -> tuple[list[str], list[str]]:
    """(arguments before ``--ros-args``, ROS arguments) that make quad_bringup.container serve live."""
    return ["--live"], settings.ros_args(prefix=f"{PROCESS}:")


def _read(log: Path) -> str:
    try:
        return log.read_text(errors="replace")
    except OSError:
        return ""


def wait_listening(log: Path, alive, timeout_s: float = 30.0) -> str:
    """The URL the bridge logged into ``log`` once listening. Raises RuntimeError when ``alive()`` turns
    False first (the process failed: a port taken meanwhile) or after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        found = _LISTENING.search(_read(log))
        if found:
            return found.group(1)
        if not alive():
            raise RuntimeError(f"the live bridge exited: {_read(log).strip().splitlines()[-3:]}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"the live bridge did not listen within {timeout_s:g} s (log: {log})")
        time.sleep(0.05)


def read_summary(log: Path) -> dict | None:
    """The bridge's summary line of ``log`` (its last one), or None."""
    lines = [m.group(1) for m in map(_SUMMARY.search, _read(log).splitlines()) if m]
    try:
        return json.loads(lines[-1]) if lines else None
    except ValueError:
        return None


def announce(url: str) -> None:
    print(f"live: {url} (Foxglove: Open connection > Foxglove WebSocket; layout: src/quad_viz/layouts/quad.json)",
          flush=True)


class LiveBridgeProcess:
    """The bridge as a process of its own (``python -m quad_viz.bridge``), in its own process group."""

    def __init__(self, settings: LiveSettings, log_dir: Path, env: dict | None = None):
        from quad_bringup.launcher import ProcessGroup

        self.group = ProcessGroup(log_dir, handle_sigterm=False)
        self.popen = self.group.start(PROCESS, [sys.executable, "-m", "quad_viz.bridge", "--ros-args",
                                                *settings.ros_args()], env=env)
        self.log = self.group.log_path(PROCESS)

    def wait_listening(self, timeout_s: float = 30.0) -> str:
        return wait_listening(self.log, lambda: self.popen.poll() is None, timeout_s)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def release(self) -> None:
        """Let it subscribe (the graph runs)."""
        if self.popen.poll() is None:
            os.kill(self.popen.pid, signal.SIGUSR1)

    def stop(self) -> dict:
        """Stop it (SIGINT, a short grace); its summary and return code (an ``error`` if it logged no summary:
        it died)."""
        self.group.stop(grace_s=3.0)
        summary = read_summary(self.log) or {"error": f"the bridge logged no summary ({self.log})"}
        return {**summary, "returncode": self.popen.returncode}


class LiveRun:
    """The bridge of one ``quad run --live`` (quad_bringup.graph_run): a process of its own, or a component
    of the container (``compose``)."""

    def __init__(self, settings: LiveSettings, compose: bool):
        self.settings, self.compose = settings, compose
        self.process: LiveBridgeProcess | None = None
        self.log: Path | None = None
        self.pid: int | None = None  # of its process (None: in the container)
        self._alive = None

    @classmethod
    def from_args(cls, args, compose: bool = False) -> LiveRun | None:
        settings = settings_from_args(args, hold=True)
        return None if settings is None else cls(settings, compose)

    def container_args(self) -> tuple[list[str], list[str]]:
        return container_args(self.settings)

    def start(self, log_dir: Path, env: dict) -> None:
        """A process of its own (before the graph's, so that its start-up is not the graph's time)."""
        self.process = LiveBridgeProcess(self.settings, log_dir, env)
        self.log, self._alive = self.process.log, lambda: self.process.popen.poll() is None
        self.pid = self.process.pid

    def attach(self, log: Path, alive) -> None:
        """The container's component: it logs into the container's log."""
        self.log, self._alive = log, alive

    def wait(self, run_dir: Path) -> bool:
        """Wait until it listens, print its URL and put it (and the pid) into ``live.json``; False (and
        why, on stderr) if it did not start."""
        from quad_recording.run_files import write_json

        try:
            url = wait_listening(self.log, self._alive)
        except RuntimeError as err:
            print(f"quad: the live bridge did not start: {err}", file=sys.stderr)
            return False
        write_json(run_dir / "live.json", {"url": url, "pid": self.pid})
        announce(url)
        return True

    def release(self) -> None:
        if self.process is not None:
            self.process.release()

    def finish(self, run_dir: Path) -> None:
        """Stop it (after the graph) and write ``live.json``."""
        from quad_recording.run_files import write_json

        if self.process is not None:
            summary = self.process.stop()
        else:
            summary = read_summary(self.log) or {"error": f"the bridge logged no summary ({self.log})"}
        write_json(run_dir / "live.json", summary)


@contextmanager
def serving(settings: LiveSettings | None):
    """The bridge beside a replay (``quad replay --live``), in this process's DDS environment: yields its URL
    (printed), stops it at the end. Nothing without settings. Raises LiveError if it does not come up."""
    if settings is None:
        yield None
        return
    log_dir = Path(tempfile.mkdtemp(prefix="quad-live-"))
    process = LiveBridgeProcess(settings, log_dir)
    try:
        try:
            url = process.wait_listening()
        except RuntimeError as err:
            raise LiveError(f"the live bridge did not start: {err}") from None
        announce(url)
        yield url
    finally:
        process.stop()
    shutil.rmtree(log_dir, ignore_errors=True)  # kept when it failed: the error names the log
