"""The recorder node: every topic of the graph, raw, into one bag, and a count of what it wrote.

Why it looks the way it does:

* **Raw subscriptions** (``raw=True``): a message arrives as its CDR bytes and goes straight into the
  MCAP file; nothing is deserialized (a few microseconds per message instead of tens).
* **KEEP_ALL, reliable** on the recorder's side, for every topic: a keep-last reader loses messages
  whenever it falls ``depth`` messages behind, and the recorder is the one node that must not lose any.
  Reliability and durability otherwise follow what the topic's publisher offers (a reliable or
  transient-local request would not match a best-effort or volatile offer).
* **Log time = the message's own stamp** (simulation time), so a lockstep run gives the same bag every
  time. The recorder therefore needs no ``use_sim_time``.
* **EventsExecutor**: about twice the throughput of the default executor on this graph.

Readiness (how the bring-up knows the recorder is subscribed before the plant starts): once the bag
is open and every subscription exists, the recorder writes ``<output_dir>/../recorder.ready``
atomically, a JSON object with its ``pid``, the ``bag`` path and the ``topics``.
:func:`wait_until_ready` waits for it. That says "the subscriptions exist"; DDS matching with the
publishers happens after the publishers appear, so a publisher that must not lose its first messages
(the plant, at tick 0) still waits until its ``get_subscription_count()`` includes the recorder.

Shutdown: on SIGINT or SIGTERM the recorder stops taking new work, drains what DDS has already
delivered (until no message arrived for ``drain_quiet_s``, and never longer than ``drain_max_s``, even
while messages keep coming), closes the bag and writes ``<output_dir>/../recorder.json`` with per-topic
counts and the signal that stopped it (``stop_reason``); a second signal skips the drain (one that came with
the first is the same request: quad_common.node_runner.StopSignals).

Watching itself and its topics: the recorder's wall-clock watch (every ``SPIN_SLICE_S``) notices when it
did not run for a while (SIGSTOP, starved of CPU: ``stalls`` in recorder.json) and, every
``WRITER_CHECK_S``, lists the writers of every topic that the topic table does not name
(quad_common.writers; ``foreign_publishers``). The run's DDS partition keeps such writers' messages out of
the bag (quad_bringup.dds), so the bag holds what the graph's own nodes published.
The open chunk is also flushed every ``flush_period_s`` of wall time, so a SIGKILL loses at most that
much (plus the summary section, which a recover tool rebuilds).

Parameters: ``output_dir`` (string, required: the bag directory to create; the recorder refuses to
start if it exists), ``topics`` (string array, optional: restrict to these names of
``quad_common.topics``), ``chunk_bytes``, ``flush_period_s``, ``drain_quiet_s``, ``drain_max_s``.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
import traceback
from pathlib import Path

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from quad_common.message_types import message_class
from quad_common.node_runner import StopSignals
from quad_common.shared_params import GRAPH_NODE_NAMES
from quad_common.topics import ALL_TOPICS, BY_NAME, QosSpec, Topic, to_rclpy_qos
from quad_common.writers import WriterWatch
from quad_recording.bag import DEFAULT_CHUNK_BYTES, BagWriter, stamp_ns_from_cdr

READY_FILE = "recorder.ready"
#: Default of ``flush_period_s``: the open chunk goes to the kernel at least this often [s of wall time].
DEFAULT_FLUSH_PERIOD_S = 1.0
SUMMARY_FILE = "recorder.json"


class RecorderError(RuntimeError):
    """A configuration the recorder refuses to start with."""


def ready_file_path(output_dir: str | Path) -> Path:
    return Path(output_dir).absolute().parent / READY_FILE


def summary_file_path(output_dir: str | Path) -> Path:
    return Path(output_dir).absolute().parent / SUMMARY_FILE


def _write_json_atomically(path: Path, data: dict) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)  # readers see the old file or the whole new one, never half of it


def subscription_qos(topic: Topic):
    """What the recorder requests: everything, kept until written; otherwise compatible with the offer."""
    offered = topic.qos
    return to_rclpy_qos(QosSpec(reliability=offered.reliability, durability=offered.durability,
                                history="keep_all", depth=max(offered.depth, 1)))


class Recorder(Node):
    """Subscribes raw to the selected topics and writes each message into a :class:`BagWriter`."""

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        output_dir = self.declare_parameter("output_dir", "").value
        requested = self.declare_parameter("topics", Parameter.Type.STRING_ARRAY).value
        chunk_bytes = self.declare_parameter("chunk_bytes", DEFAULT_CHUNK_BYTES).value
        self.flush_period_s = float(self.declare_parameter("flush_period_s", DEFAULT_FLUSH_PERIOD_S).value)
        self.drain_quiet_s = float(self.declare_parameter("drain_quiet_s", 0.2).value)
        self.drain_max_s = float(self.declare_parameter("drain_max_s", 5.0).value)

        if not output_dir:
            raise RecorderError("parameter output_dir (the bag directory to create) is required")
        self.output_dir = Path(output_dir).absolute()
        if self.output_dir.exists():
            raise RecorderError(f"output_dir {self.output_dir} exists already; refusing to overwrite it")
        if requested:
            unknown = [n for n in requested if n not in BY_NAME]
            if unknown:
                raise RecorderError(f"unknown topics {unknown}; known: {sorted(BY_NAME)}")
            self.topics = [BY_NAME[n] for n in requested]
        else:
            self.topics = list(ALL_TOPICS)

        self.output_dir.parent.mkdir(parents=True, exist_ok=True)
        # A ready file from an earlier recorder in the same run directory would mislead the launcher.
        ready_file_path(self.output_dir).unlink(missing_ok=True)
        self.bag = BagWriter(self.output_dir, chunk_bytes=int(chunk_bytes))
        self.rejected: dict[str, int] = {}
        self.out_of_order: dict[str, int] = {}
        self.stop_reason: str | None = None
        self.stalls = {"count": 0, "total_s": 0.0, "max_s": 0.0}
        self._started = time.monotonic()
        subscriptions = {}
        for topic in self.topics:
            self.bag.add_topic(topic.name, topic.type_name, topic.qos)
            subscriptions[topic.name] = self.create_subscription(
                message_class(topic.type_name), topic.name, self._callback_for(topic.name, topic.type_name),
                subscription_qos(topic), raw=True)
        self.writers = WriterWatch(self, subscriptions, GRAPH_NODE_NAMES)
        self.get_logger().info(f"recording {len(self.topics)} topics into {self.output_dir}")

    def _callback_for(self, topic: str, type_name: str):
        write_raw = self.bag.write_raw
        last = [-1]  # log time of the previous message on this topic

        def on_message(data: bytes) -> None:
            try:
                log_time = stamp_ns_from_cdr(data, type_name)
            except ValueError as e:
                # Not writable with a meaningful log time; counted, reported, never fatal.
                if topic not in self.rejected:
                    self.get_logger().error(f"{topic}: message rejected: {e}")
                self.rejected[topic] = self.rejected.get(topic, 0) + 1
                return
            if log_time < last[0]:
                self.out_of_order[topic] = self.out_of_order.get(topic, 0) + 1
            last[0] = log_time
            write_raw(topic, log_time, data)

        return on_message

    @property
    def received(self) -> int:
        return self.bag.total + sum(self.rejected.values())

    def write_ready_file(self) -> Path:
        path = ready_file_path(self.output_dir)
        _write_json_atomically(path, {"pid": os.getpid(), "bag": str(self.output_dir),
                                      "topics": [t.name for t in self.topics]})
        return path

    def finish(self, error: str | None = None) -> dict:
        """Close the bag and write the summary (recorder.json); the summary as a dict."""
        closed = True
        try:
            self.bag.close()
        except Exception:
            closed = False
            error = (error + "\n" if error else "") + traceback.format_exc()
        summary = {
            "bag": self.output_dir.name,  # beside this file (no machine path: the run directory can move)
            "clean": error is None and closed,
            "error": error,
            "stop_reason": self.stop_reason,
            "counts": dict(self.bag.counts),
            "total": self.bag.total,
            "rejected": dict(self.rejected),
            "out_of_order": dict(self.out_of_order),
            "foreign_publishers": self.writers.found,
            "stalls": self.stalls if self.stalls["count"] else None,
            "wall_time_s": round(time.monotonic() - self._started, 3),
        }
        ready_file_path(self.output_dir).unlink(missing_ok=True)
        _write_json_atomically(summary_file_path(self.output_dir), summary)
        return summary


SPIN_SLICE_S = 0.1  # how often the spin looks for a signal and whether the bag flush is due
WRITER_CHECK_S = 0.1  # how often the recorder lists the writers of one of its topics, in turn (once the graph ticks)
#: A gap between two watch runs longer than this is the recorder itself not running (stopped, starved).
STALL_RECORD_S = 0.3


class SpinUntilStopped:
    """Spins the recorder (and, composed, the graph's nodes) until a signal arrives or one of ``ends``
    completes (a composed node's ``done``); a wall-clock timer on the recorder sees the signal and
    flushes the bag every ``flush_period_s``.

    Why a future and a timer rather than a flag checked between bounded spins: in rclpy 7.1 the
    EventsExecutor's ``spin_until_future_complete(f, timeout_sec)`` honours the timeout only when its
    queue runs dry, and a lockstep graph keeps it busy, so such a loop would not see a signal until the
    plant finished (measured). Done callbacks and timers run inside the spin, so they always do. And
    not ``spin_once`` per message in a Python loop: at about 3000 messages a second that loop's
    bookkeeping (``rclpy.ok()``, the clock, the flush check) was 10-15 % of the recorder's CPU (py-spy).
    """

    def __init__(self, recorder: Recorder, stop: StopSignals, ends=()):
        self.future = Future()
        self.recorder = recorder
        self.stop = stop
        self._last_flush = self._last_watch = self._last_writer_check = time.monotonic()
        self._writer_runs = 0
        for end in ends:
            end.add_done_callback(self._end)
        self.timer = recorder.create_timer(SPIN_SLICE_S, self._watch,
                                           clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _end(self, reason) -> None:
        if not self.future.done():
            self.future.set_result(reason)

    def _watch(self) -> None:
        if self.stop.count:
            self._end("signal")
        now = time.monotonic()
        gap, self._last_watch = now - self._last_watch, now
        if gap > STALL_RECORD_S:
            stalls = self.recorder.stalls
            stalls["count"] += 1
            stalls["total_s"] = round(stalls["total_s"] + gap, 3)
            stalls["max_s"] = round(max(stalls["max_s"], gap), 3)
            self.recorder.get_logger().warning(f"the recorder did not run for {gap:.2f} s (stopped or starved)")
        if now - self._last_flush >= self.recorder.flush_period_s:
            self.recorder.bag.flush()
            self._last_flush = now
        # Only once the graph ticks (its first /clock): before, the graph's own writers are still appearing,
        # and a writer's node name is discovered after the writer itself (quad_common.writers).
        if self.recorder.bag.counts.get("/clock") and now - self._last_writer_check >= WRITER_CHECK_S:
            self._last_writer_check = now
            self._writer_runs += 1
            watch = self.recorder.writers
            for writer in watch.check(watch.next_topics(self._writer_runs)):
                self.recorder.get_logger().error(f"foreign writer on {writer.topic}: node {writer.node!r} (gid "
                                                 f"{writer.gid}); the topic table names another publisher")

    def spin(self, executor) -> None:
        while not self.stop.count and not self.future.done() and rclpy.ok():
            # Bounded, although the bound only applies when idle (see above and run_node).
            executor.spin_until_future_complete(self.future, timeout_sec=SPIN_SLICE_S)
        self.recorder.destroy_timer(self.timer)


def _drain(node: Recorder, executor, stop: StopSignals) -> None:
    """Take what DDS has delivered already: spin until quiet for drain_quiet_s, and never longer than
    drain_max_s (a graph that keeps publishing must not keep the recorder from closing its bag)."""
    start = last_change = time.monotonic()
    seen = node.received
    while stop.count < 2 and rclpy.ok():
        executor.spin_once(timeout_sec=min(0.05, node.drain_quiet_s))
        now = time.monotonic()
        if now - start >= node.drain_max_s:
            return
        if node.received != seen:
            seen, last_change = node.received, now
        elif now - last_change >= node.drain_quiet_s:
            return


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopSignals()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    try:
        node = Recorder()
    except RecorderError as e:
        print(f"recorder: {e}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    executor = EventsExecutor()
    executor.add_node(node)
    node.write_ready_file()
    error = None
    try:
        SpinUntilStopped(node, stop).spin(executor)
        _drain(node, executor, stop)
    except Exception:
        error = traceback.format_exc()
        node.get_logger().error(error)
    finally:
        node.stop_reason = stop.reason
        summary = node.finish(error)
        node.get_logger().info(f"wrote {summary['total']} messages: {summary['counts']}")
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if summary["clean"] else 1


def wait_until_ready(output_dir: str | Path, timeout: float = 30.0, *, pid: int | None = None,
                     alive=None) -> dict:
    """Wait for the recorder of ``output_dir`` to write its ready file; the file's contents.

    Args:
        pid: if given, only a ready file written by this process counts.
        alive: optional callable; when it returns False (the recorder exited) waiting stops at once.

    Raises:
        TimeoutError, or RuntimeError if ``alive()`` turned False first.
    """
    path = ready_file_path(output_dir)
    deadline = time.monotonic() + timeout
    while True:
        try:
            info = json.loads(path.read_text())
            if pid is None or info.get("pid") == pid:
                return info
        except (OSError, ValueError):
            pass
        if alive is not None and not alive():
            raise RuntimeError(f"recorder exited before it was ready ({path})")
        if time.monotonic() >= deadline:
            raise TimeoutError(f"recorder not ready after {timeout} s ({path} missing)")
        time.sleep(0.02)


def read_summary(output_dir: str | Path) -> dict:
    """The recorder.json written when the recorder of ``output_dir`` stopped."""
    return json.loads(summary_file_path(output_dir).read_text())


if __name__ == "__main__":
    sys.exit(main())
