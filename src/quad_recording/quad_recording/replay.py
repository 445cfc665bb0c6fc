"""``quad replay RUN_OR_BAG``: republish a recorded run over DDS, with its timing and QoS (``ros2 bag play``).

**What is sent.** Every message goes out as the CDR bytes the recorder stored (``Publisher.publish(bytes)``:
nothing is decoded or re-encoded), on a publisher of the recorded type, with the QoS the original
publisher offered (``offered_qos_profiles`` of the bag, mapped by :func:`quad_recording.bag.qos_from_offered`).
Messages go out in log-time order; those with equal log times keep the order they have in the file
(the order the recorder received them).

**Timing.** Log time is simulation time (each message's stamp). A message with log time ``t`` is due
``(t - t_start) / rate`` seconds of wall time after playback started, where ``t_start`` is the first
log time plus ``--start-offset``. The schedule is absolute (:class:`Pacer`), so a late message does not
delay the ones after it, and pausing shifts the whole remaining schedule.

**Options** follow ``ros2 bag play``: ``--rate``, ``--loop``, ``--topics``, ``--exclude-topics``,
``--remap FROM:=TO``, ``--start-offset``, ``--start-paused``, ``--clock [HZ]``, ``--disable-keyboard-controls``,
plus ``--wait-for-subscribers N`` (ours: wait until every publisher has N matched subscribers before the
first message, so a subscriber that started with the replay misses nothing; volatile topics do not
resend). The player node (``quad_replay``) offers ``~/pause``, ``~/resume`` and ``~/toggle_paused``
(``std_srvs/srv/Trigger``), as rosbag2's player does; with a terminal on stdin the space key toggles
pause too.

**Clock.** ``--clock HZ`` publishes ``rosgraph_msgs/Clock`` at HZ (wall) carrying the replay's current
simulation time (it stands still while paused), so nodes with ``use_sim_time`` follow the replay. The
bag's own ``/clock`` is then not republished.

**Domain.** By default the environment's DDS settings (``ROS_DOMAIN_ID``, the user's own nodes);
``--domain-id N`` uses domain N with the project's loopback-only profile (quad_bringup.dds).

**Gaps.** A stretch of more than ``MAX_GAP_S`` of recorded time without any message (a bag holding one
message stamped far in the future, say) is not waited out: the schedule skips it, and the banner says how
much was skipped (``ros2 bag play`` would wait, forever in practice). The stamps are still sent unchanged.

**Unfinished bags.** A recording still being written (an MCAP file without a footer and without a
``metadata.yaml`` listing it) is read leniently (quad_recording.bag_tools.scan_mcap): only its complete
records are replayed, and a note says so. A file listed in a ``metadata.yaml`` but without a footer was
cut after it was finished: that is an error (``quad bag recover`` restores what is left).
"""

from __future__ import annotations

import math
import select
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Schema

from quad_common.topics import BY_NAME, CLOCK, QosSpec
from quad_recording.bag import qos_from_offered
from quad_recording.bag_tools import parse_qos_text, resolve_bag
from quad_recording.mcap_files import MCAP_MAGIC, BagError, scan_mcap

#: Recorded time without any message beyond which the schedule skips ahead (see the module doc): longer
#: than any pause of the graph's own (its slowest topic is the outer rate, 10 ms).
MAX_GAP_S = 10.0


class ReplayError(BagError):
    """Bad replay input (an unknown topic, a bad remap, an unusable rate); the message says why."""


# -- Reading the recording -----------------------------------------------------------------------------

@dataclass(frozen=True)
class RecordedTopic:
    name: str
    type_name: str
    qos: QosSpec
    count: int


@dataclass
class Recording:
    """Every message of a bag, raw, in replay order."""

    source: Path
    run_dir: Path | None
    topics: dict[str, RecordedTopic]
    #: ``(topic, log_time_ns, cdr_bytes)`` sorted by log time (stable: file order within a log time).
    messages: list[tuple[str, int, bytes]]
    #: None for a finished bag; otherwise what was left out of an unfinished one.
    note: str | None = None


def _unfinished_mcap(path: Path) -> Path | None:
    """The MCAP file of a recording still being written at ``path`` (an MCAP file that no metadata.yaml
    lists), or None."""
    if path.is_dir():
        if (path / "bag").is_dir():
            path = path / "bag"
        if (path / "metadata.yaml").exists():
            return None
        files = sorted(path.glob("*.mcap"))
        if len(files) != 1:
            return None
        path = files[0]
    if not path.is_file() or (path.parent / "metadata.yaml").exists():
        return None
    try:
        with path.open("rb") as f:
            return path if f.read(len(MCAP_MAGIC)) == MCAP_MAGIC else None
    except OSError:
        return None


def load_recording(path: str | Path) -> Recording:
    """Read a run directory, bag directory or MCAP file for replay (see the module doc on unfinished bags).

    Raises:
        BagError: not a bag, a truncated or corrupt finished bag, an unfinished one without any complete
            message; the message names the path and the problem.
    """
    given = Path(path)
    note = None
    try:
        ref = resolve_bag(given)
        files, run_dir = list(ref.mcap_files), ref.run_dir
    except BagError as err:
        unfinished = _unfinished_mcap(given) if given.exists() else None
        if unfinished is None:
            raise
        files, run_dir, note = [unfinished], None, str(err)
        parent = unfinished.parent
        for candidate in (parent, parent.parent):
            if (candidate / "params.yaml").is_file():
                run_dir = candidate
                break
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[tuple[str, int, bytes]] = []
    described: dict[str, tuple[str, QosSpec]] = {}  # topic -> (type, QoS), over every file
    for file in files:
        schemas.clear()  # ids are per file
        channels.clear()
        result = scan_mcap(file, on_schema=lambda s: schemas.__setitem__(s.id, s),
                           on_channel=lambda c: channels.__setitem__(c.id, c),
                           on_message=lambda cid, log, _pub, data: messages.append((channels[cid].topic, log, data)))
        if result.corrupt_chunks:
            raise BagError(f"{file} is corrupt: {'; '.join(result.corrupt_chunks[:3])}")
        if note is not None:
            if not messages:
                raise BagError(f"{file} holds no complete message yet (an unfinished recording of {result.size} "
                               f"bytes)")
            note = (f"{file} is not finished (no MCAP footer: still being written, or its writer died); replaying "
                    f"its {len(messages)} complete messages only ({result.size - result.valid_end} bytes after "
                    f"them left out)")
        for ch in channels.values():
            if ch.message_encoding != "cdr":
                raise BagError(f"{given}: topic {ch.topic} is encoded {ch.message_encoding!r}; only CDR can be "
                               f"replayed")
            schema = schemas.get(ch.schema_id)
            known = BY_NAME.get(ch.topic)
            type_name = schema.name if schema is not None else known.type_name if known is not None else "?"
            described.setdefault(ch.topic, (type_name, qos_from_offered(parse_qos_text(
                ch.metadata.get("offered_qos_profiles")))))
    counts = Counter(topic for topic, _, _ in messages)
    topics = {name: RecordedTopic(name, type_name, qos, counts.get(name, 0))
              for name, (type_name, qos) in described.items()}
    messages.sort(key=lambda m: m[1])
    return Recording(given, run_dir, topics, messages, note)


# -- Choosing what to play -------------------------------------------------------------------------------

def select_topics(recorded: dict[str, RecordedTopic], topics: list[str] | None = None,
                  exclude: list[str] | None = None) -> list[str]:
    """The recorded topics to play: ``topics`` (all when None) minus ``exclude``, in the bag's order.

    Raises:
        ReplayError: a name in either list that the bag does not hold, listing the bag's topics.
    """
    for option, names in (("--topics", topics), ("--exclude-topics", exclude)):
        unknown = [n for n in names or () if n not in recorded]
        if unknown:
            raise ReplayError(f"{option}: the bag has no topic {', '.join(unknown)}; its topics are: "
                              f"{', '.join(sorted(recorded))}")
    chosen = [n for n in recorded if (topics is None or n in topics) and n not in (exclude or ())]
    if not chosen:
        raise ReplayError("no topic left to play (every recorded topic was excluded)")
    return chosen


def parse_remaps(remaps: list[str] | None, recorded: dict[str, RecordedTopic]) -> dict[str, str]:
    """``["FROM:=TO", ...]`` -> ``{FROM: TO}``. Raises ReplayError for a malformed rule or an unknown FROM."""
    out: dict[str, str] = {}
    for rule in remaps or ():
        src, sep, dst = rule.partition(":=")
        if not sep or not src.startswith("/") or not dst.startswith("/") or ":=" in dst:
            raise ReplayError(f"--remap {rule!r}: expected /FROM:=/TO (absolute topic names)")
        if src not in recorded:
            raise ReplayError(f"--remap {rule!r}: the bag has no topic {src}; its topics are: "
                              f"{', '.join(sorted(recorded))}")
        if src in out:
            raise ReplayError(f"--remap: {src} is remapped twice ({out[src]} and {dst})")
        out[src] = dst
    return out


# -- Pacing ------------------------------------------------------------------------------------------------

class Pacer:
    """Maps replay (simulation) time to wall time at ``rate``, with pause and resume.

    While running, replay time ``sim(now) = sim0 + (now - wall0) * rate``; pausing freezes it and resuming
    re-anchors ``wall0``, so the remaining schedule moves by the length of the pause. Times: wall in
    seconds (a monotonic clock), replay time in nanoseconds.
    """

    def __init__(self, start_ns: int, rate: float, now: float, paused: bool = False):
        self.rate = rate
        self.sim0, self.wall0, self.paused = start_ns, now, paused

    def sim_now(self, now: float) -> int:
        if self.paused:
            return self.sim0
        return self.sim0 + round((now - self.wall0) * self.rate * 1e9)

    def due(self, log_ns: int) -> float:
        """Wall time at which ``log_ns`` is due (inf while paused)."""
        if self.paused:
            return math.inf
        return self.wall0 + (log_ns - self.sim0) / (self.rate * 1e9)

    def pause(self, now: float) -> bool:
        if self.paused:
            return False
        self.sim0, self.paused = self.sim_now(now), True
        return True

    def resume(self, now: float) -> bool:
        if not self.paused:
            return False
        self.wall0, self.paused = now, False
        return True


# -- Playing ---------------------------------------------------------------------------------------------

@dataclass
class PlayOptions:
    rate: float = 1.0
    loop: bool = False
    topics: list[str] | None = None
    exclude_topics: list[str] | None = None
    remap: list[str] = field(default_factory=list)
    start_offset_s: float = 0.0
    start_paused: bool = False
    clock_hz: float | None = None
    wait_for_subscribers: int = 0
    wait_timeout_s: float = 30.0
    keyboard: bool = True


@dataclass
class PlayReport:
    published: Counter = field(default_factory=Counter)
    loops: int = 0
    clock_messages: int = 0
    wall_s: float = 0.0  # first to last message, pauses included
    #: How late messages went out against their due time [s]: the largest, and the sum over all.
    max_lateness_s: float = 0.0
    lateness_sum_s: float = 0.0
    interrupted: bool = False
    acknowledged: bool = True


def _plan(recording: Recording, options: PlayOptions):
    """(topics to play, remaps, the messages to play, start log time): every input check before DDS starts."""
    if not (options.rate > 0 and math.isfinite(options.rate)):
        raise ReplayError(f"--rate must be a positive number, got {options.rate}")
    if not (options.start_offset_s >= 0 and math.isfinite(options.start_offset_s)):
        raise ReplayError(f"--start-offset must be a non-negative number of seconds, got {options.start_offset_s}")
    if options.clock_hz is not None and not (options.clock_hz > 0 and math.isfinite(options.clock_hz)):
        raise ReplayError(f"--clock must be a positive frequency, got {options.clock_hz}")
    if not recording.messages:
        raise ReplayError(f"{recording.source} holds no message to replay")
    chosen = select_topics(recording.topics, options.topics, options.exclude_topics)
    if options.clock_hz is not None and CLOCK.name in chosen:
        chosen.remove(CLOCK.name)  # we publish our own
    remaps = parse_remaps(options.remap, recording.topics)
    from quad_common.message_types import message_class

    classes = {}
    for name in chosen:
        try:
            classes[name] = message_class(recording.topics[name].type_name)
        except LookupError as err:
            raise ReplayError(f"{recording.source}: topic {name} cannot be replayed: {err}") from None
    start = recording.messages[0][1] + round(options.start_offset_s * 1e9)
    wanted = set(chosen)
    plan = [m for m in recording.messages if m[0] in wanted and m[1] >= start]
    if not plan:
        raise ReplayError(f"nothing to play: --start-offset {options.start_offset_s} s is past the last message "
                          f"of the chosen topics")
    return chosen, remaps, classes, plan, start


def pace_times(log_times: list[int], start_ns: int, max_gap_ns: int = round(MAX_GAP_S * 1e9)):
    """When each message is due, in recorded time, with every gap longer than ``max_gap_ns`` shortened to
    zero; and the gaps skipped, as (log time after the gap, seconds skipped)."""
    paced, skipped, shift, previous = [], [], 0, start_ns
    for log_ns in log_times:
        if log_ns - previous > max_gap_ns:
            shift += log_ns - previous
            skipped.append((log_ns, (log_ns - previous) * 1e-9))
        previous = log_ns
        paced.append(log_ns - shift)
    return paced, skipped


class _Keyboard:
    """Space toggles pause when stdin is a terminal (cbreak mode, restored on close)."""

    def __init__(self, on_space):
        import termios
        import tty

        self._fd = sys.stdin.fileno()
        self._saved = termios.tcgetattr(self._fd)
        tty.setcbreak(self._fd)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, args=(on_space,), daemon=True)
        self._thread.start()

    def _read(self, on_space) -> None:
        import os

        while not self._stop.is_set():
            ready, _, _ = select.select([self._fd], [], [], 0.2)
            if ready and os.read(self._fd, 1) == b" ":
                on_space()

    def close(self) -> None:
        import termios

        self._stop.set()
        self._thread.join(timeout=1.0)
        termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)


class Player:
    """Plays a :class:`Recording` from one rclpy node (``quad_replay``); see the module doc."""

    NODE_NAME = "quad_replay"

    def __init__(self, recording: Recording, options: PlayOptions, log=print):
        self.recording, self.options, self.log = recording, options, log
        self.chosen, self.remaps, self.classes, self.plan, self.start_ns = _plan(recording, options)
        self.paced, self.skipped = pace_times([m[1] for m in self.plan], self.start_ns)
        self._cond = threading.Condition()
        self._pacer: Pacer | None = None
        self._paused_request = options.start_paused

    # Pause control (services, keyboard): safe from any thread.
    def set_paused(self, paused: bool | None) -> bool:
        """Pause (True), resume (False) or toggle (None); True if the state changed."""
        with self._cond:
            now = time.monotonic()
            target = (not self._paused_request) if paused is None else paused
            changed = target != self._paused_request
            self._paused_request = target
            if self._pacer is not None:
                (self._pacer.pause if target else self._pacer.resume)(now)
            self._cond.notify_all()
        if changed:
            self.log("replay: paused" if target else "replay: resumed")
        return changed

    def _services(self, node):
        from std_srvs.srv import Trigger

        def handler(paused, verb):
            def call(_request, response):
                changed = self.set_paused(paused)
                response.success = True
                response.message = f"{verb}" if changed else "no change"
                return response
            return call

        return [node.create_service(Trigger, f"~/{name}", handler(paused, name))
                for name, paused in (("pause", True), ("resume", False), ("toggle_paused", None))]

    def run(self) -> PlayReport:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from quad_common.topics import to_rclpy_qos

        context = rclpy.Context()
        # args=[]: rcl would otherwise read our own command line (sys.argv) as ROS arguments, and take a
        # --remap FROM:=TO for its deprecated remap syntax (a warning, and the remap applied twice).
        rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
        report = PlayReport()
        keyboard = node = executor = spinner = None
        stop_spinning = threading.Event()
        try:
            node = rclpy.create_node(self.NODE_NAME, context=context)
            self._services(node)
            pubs = {name: node.create_publisher(self.classes[name], self.remaps.get(name, name),
                                                to_rclpy_qos(self.recording.topics[name].qos))
                    for name in self.chosen}
            clock_pub = None
            if self.options.clock_hz is not None:
                from rosgraph_msgs.msg import Clock

                clock_pub = node.create_publisher(Clock, CLOCK.name, to_rclpy_qos(CLOCK.qos))
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            spinner = threading.Thread(target=self._spin, args=(executor, stop_spinning), daemon=True)
            spinner.start()
            if self.options.keyboard and sys.stdin is not None and sys.stdin.isatty():
                keyboard = _Keyboard(lambda: self.set_paused(None))
            try:
                self._wait_for_subscribers(pubs)
                self.log(self._banner())
                while True:
                    self._play_once(pubs, clock_pub, report)
                    report.loops += 1
                    if not self.options.loop:
                        break
            except KeyboardInterrupt:
                report.interrupted = True
            report.acknowledged = self._wait_acked(list(pubs.values()) + ([clock_pub] if clock_pub else []))
        finally:
            if keyboard is not None:
                keyboard.close()
            # The service thread must be out of rcl before the node and context go (a thread still inside
            # spin_once at exit aborts the process: "terminate called without an active exception").
            stop_spinning.set()
            if spinner is not None:
                spinner.join()
            if executor is not None:
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown(context=context)
        return report

    @staticmethod
    def _spin(executor, stop: threading.Event) -> None:
        """Serve the pause services until told to stop (from the main thread, before shutdown)."""
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    def _banner(self) -> str:
        opts = self.options
        text = (f"replay: {len(self.plan)} messages on {len(self.chosen)} topics from {self.recording.source}, "
                f"rate {opts.rate:g}" + (", looping" if opts.loop else "") +
                (f", /clock at {opts.clock_hz:g} Hz" if opts.clock_hz else "") +
                (", paused (space, or call ~/resume)" if opts.start_paused else ""))
        if self.recording.note:
            text += f"\nreplay: note: {self.recording.note}"
        for log_ns, seconds in self.skipped:
            text += (f"\nreplay: note: no message for {seconds:.1f} s of recorded time before log time {log_ns} ns: "
                     f"skipped (longer than {MAX_GAP_S:g} s)")
        return text

    def _wait_for_subscribers(self, pubs) -> None:
        need = self.options.wait_for_subscribers
        if need <= 0:
            return
        deadline = time.monotonic() + self.options.wait_timeout_s
        while True:
            short = [f"{pub.topic_name} ({pub.get_subscription_count()}/{need})" for pub in pubs.values()
                     if pub.get_subscription_count() < need]
            if not short:
                return
            if time.monotonic() > deadline:
                raise ReplayError(f"--wait-for-subscribers {need}: still short after {self.options.wait_timeout_s} "
                                  f"s: {', '.join(short)}")
            time.sleep(0.01)

    def _play_once(self, pubs, clock_pub, report: PlayReport) -> None:
        clock_period = 1.0 / self.options.clock_hz if clock_pub is not None else math.inf
        clock_msg = None
        if clock_pub is not None:
            from rosgraph_msgs.msg import Clock

            clock_msg = Clock()
        with self._cond:
            self._pacer = Pacer(self.start_ns, self.options.rate, time.monotonic(), paused=self._paused_request)
        # Without --clock there is no clock to publish: never "due" (a past time here made the wait below
        # return at once, a busy loop of 7.7 s CPU for an 8 s replay).
        next_clock = time.monotonic() if clock_pub is not None else math.inf
        first_wall = None
        last_wall = 0.0
        shift = 0  # recorded time skipped so far (pace_times): the clock shows recorded time
        i = 0
        while i < len(self.plan):
            topic, log_ns, data = self.plan[i]
            with self._cond:
                now = time.monotonic()
                due = self._pacer.due(self.paced[i])
                if clock_pub is not None and now >= next_clock:
                    # Never ahead of the next message still to send: a player that lags (a loaded machine, a
                    # high --rate) would otherwise show a time past the bag's end, then step back to it.
                    replay_ns = min(max(self._pacer.sim_now(now) + shift, 0), log_ns)
                    clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(replay_ns, 1_000_000_000)
                    clock_pub.publish(clock_msg)
                    report.clock_messages += 1
                    next_clock = max(next_clock + clock_period, now)
                    continue
                if now < due:
                    self._cond.wait(timeout=min(due, next_clock) - now if math.isfinite(min(due, next_clock))
                                    else 0.2)
                    continue
            pubs[topic].publish(data)
            shift = log_ns - self.paced[i]
            report.published[topic] += 1
            last_wall = time.monotonic()
            if first_wall is None:
                first_wall = last_wall
            report.lateness_sum_s += last_wall - due
            report.max_lateness_s = max(report.max_lateness_s, last_wall - due)
            i += 1
        if clock_pub is not None:  # the last message's time, so sim-time nodes see the end
            clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(self.plan[-1][1], 1_000_000_000)
            clock_pub.publish(clock_msg)
            report.clock_messages += 1
        report.wall_s += last_wall - (first_wall or last_wall)

    @staticmethod
    def _wait_acked(pubs, timeout_s: float = 5.0) -> bool:
        """Reliable subscribers get everything before we leave (our process takes its history with it)."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        ok = True
        for pub in pubs:
            left = max(deadline - time.monotonic(), 0.001)
            try:
                ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
            except Exception:
                ok = False
        return ok


def format_report(report: PlayReport) -> str:
    total = sum(report.published.values())
    lines = [f"replay: published {total} messages on {len(report.published)} topics in {report.wall_s:.3f} s of wall "
             f"time" + (f" over {report.loops} loops" if report.loops > 1 else "") +
             f"; lateness max {report.max_lateness_s * 1e3:.1f} ms, mean "
             f"{report.lateness_sum_s / max(total, 1) * 1e3:.2f} ms"]
    if report.clock_messages:
        lines.append(f"replay: published {report.clock_messages} /clock messages")
    if report.interrupted:
        lines.append("replay: interrupted (Ctrl-C)")
    if not report.acknowledged:
        lines.append("replay: warning: some reliable subscribers had not acknowledged everything when we left")
    return "\n".join(lines)
