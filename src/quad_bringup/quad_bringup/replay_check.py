"""``quad replay --check NODE RUN``: regression-test one controller node against a recorded run.

The node (altitude, position, observer, attitude or reference) runs as its own process, the way
``quad run`` starts it, with the run's effective parameters (``params.yaml``, plus ``--set`` overrides
validated like ``quad run``'s), in a private DDS domain (quad_bringup.dds lease, loopback profile). This
process plays every other node: it feeds the node, over DDS, the messages the bag recorded on the topics
the node subscribes to (per quad_common.topics; ``/clock`` included, the node runs on sim time), collects
what the node publishes, and compares it message by message (matched by stamp, i.e. by tick) and field
by field with what the bag recorded on the same topics.

* **Handshake**: the checked node gets ``graph.nodes = [NODE, recorder]``, so its publishers wait for
  one subscriber each (the table lists the recorder on every topic): ours, which exist before the node
  starts. We feed nothing before the node has announced ``ready`` and matched our publishers.
* **Lockstep feeding**: inputs go out in log-time order, never more than ``WINDOW_TICKS`` ticks ahead of
  the oldest recorded output not yet answered. The node's gates need complete ticks, and the window
  keeps each topic's backlog far below the depth of the reliable keep-last queues (1000).
* **What is compared**: the ticks for which the bag holds outputs of the node. A run that ended early
  (a limit, a fault) is compared as far as it went. Switches on ``/diagnostics``: a scheduled switch
  (the ``schedule`` parameter) happens in the checked node too; a switch the checked node does not make
  at the same tick (a runtime ``quad param set``, whose new values the bag does not hold) ends the
  comparison at that tick, and the report says so.
* **Result**: per field the largest absolute difference and the first tick beyond ``--tolerance``; exit
  0 when every compared field is within it and no recorded output is missing, 1 on a mismatch, 3 when
  the node did not answer every tick (it died, or sent nothing for ``--timeout`` seconds), 2 for bad
  input (not a run, a real-time run, an unknown node or parameter).
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from quad_common.topics import ALL_TOPICS, CLOCK, DIAGNOSTICS, Topic
from quad_recording.bag_export import flatten_message
from quad_recording.bag_tools import BagError
from quad_recording.replay import Recording, load_recording

CHECK_NODES = {"altitude": "altitude_controller", "position": "position_controller",
               "observer": "disturbance_observer", "attitude": "attitude_controller", "reference": "reference"}
#: How far (in ticks) inputs may run ahead of the oldest unanswered recorded output: 10 outer periods.
WINDOW_TICKS = 50
CHECKER_NODE = "replay_check"

EXIT_MATCH, EXIT_MISMATCH, EXIT_BAD_INPUT, EXIT_INCOMPLETE = 0, 1, 2, 3


class CheckError(BagError):
    """Input the check cannot use; the message says why."""


def resolve_node(name: str) -> str:
    if name in CHECK_NODES.values():
        return name
    if name in CHECK_NODES:
        return CHECK_NODES[name]
    raise CheckError(f"--check {name!r}: not a controller node; choose one of {', '.join(CHECK_NODES)} "
                     f"(or {', '.join(CHECK_NODES.values())})")


def node_topics(node: str) -> tuple[list[Topic], list[Topic]]:
    """(inputs, outputs) of a node per the topic table: what it subscribes to (``/clock`` too: every node
    runs on sim time) and what it publishes (``/diagnostics`` aside)."""
    inputs = [t for t in ALL_TOPICS if node in t.subscribers or (t is CLOCK and node != t.publisher)]
    outputs = [t for t in ALL_TOPICS if t.publisher == node]
    return inputs, outputs


def check_parameters(run_dir: Path, node: str, overrides: list[str]) -> dict:
    """The node's parameters of the run, with ``--set`` overrides (``NODE.PARAM`` or ``/**.PARAM``),
    validated against its schema. Raises CheckError or ParameterError."""
    from quad_bringup.graph_config import NODE_BY_NAME, parse_override
    from quad_common.params import read_parameter_file

    params = read_parameter_file(run_dir / "params.yaml")
    if node not in params:
        raise CheckError(f"{run_dir / 'params.yaml'} has no section for {node}")
    spec = NODE_BY_NAME[node]
    values = spec.full_schema.validate(params[node], node=node, source=str(run_dir / "params.yaml"))
    for text in overrides:
        target, param, value = parse_override(text)
        if target not in (node, "/**"):
            raise CheckError(f"--set {text}: only the checked node ({node}) or /** can be overridden")
        if param not in spec.full_schema.names:
            raise CheckError(f"--set {text}: {param!r} is not a parameter of {node}")
        values = spec.full_schema.validate({**values, param: value}, node=node, source="the command line (--set)")
    if values["graph.mode"] != "lockstep":
        raise CheckError(f"{run_dir} is a {values['graph.mode']} run: only a lockstep run is deterministic "
                         f"enough to check against")
    return values


# -- Comparison (pure) ----------------------------------------------------------------------------------

@dataclass
class FieldDiff:
    topic: str
    field: str
    max_abs: float = 0.0
    first_tick: int | None = None  # first tick where |diff| > tolerance
    first_values: tuple[float, float] | None = None  # (recorded, checked) there


@dataclass
class Comparison:
    tolerance: float
    ticks: list[int] = field(default_factory=list)  # ticks compared
    diffs: dict[tuple[str, str], FieldDiff] = field(default_factory=dict)
    missing: dict[str, list[int]] = field(default_factory=dict)  # recorded, never produced
    extra: dict[str, int] = field(default_factory=dict)  # produced for ticks the bag does not hold
    bit_identical: bool = True

    @property
    def mismatched(self) -> list[FieldDiff]:
        return sorted((d for d in self.diffs.values() if d.first_tick is not None),
                      key=lambda d: (d.first_tick, d.topic, d.field))

    @property
    def ok(self) -> bool:
        return not self.mismatched and not any(self.missing.values())


def compare_outputs(recorded: dict[str, dict[int, dict]], produced: dict[str, dict[int, dict]],
                    tolerance: float, until_tick: int | None = None) -> Comparison:
    """Compare flattened messages per topic and tick (``{topic: {tick: {field: value}}}``) up to and
    excluding ``until_tick``. A field present on one side only counts as an infinite difference; two NaNs
    are equal."""
    result = Comparison(tolerance)
    ticks = set()
    for topic, by_tick in recorded.items():
        mine = produced.get(topic, {})
        keep = sorted(k for k in by_tick if until_tick is None or k < until_tick)
        result.missing[topic] = [k for k in keep if k not in mine]
        result.extra[topic] = sum(1 for k in mine if k not in by_tick)
        for k in keep:
            if k not in mine:
                continue
            ticks.add(k)
            rec, got = by_tick[k], mine[k]
            for name in sorted(set(rec) | set(got)):
                a, b = rec.get(name, math.nan), got.get(name, math.nan)
                if name not in rec or name not in got:
                    diff = math.inf
                elif a == b or (a != a and b != b):
                    diff = 0.0
                else:
                    diff = abs(a - b) if math.isfinite(a) and math.isfinite(b) else math.inf
                d = result.diffs.setdefault((topic, name), FieldDiff(topic, name))
                if diff > 0.0:
                    result.bit_identical = False
                if diff > d.max_abs:
                    d.max_abs = diff
                if diff > tolerance and d.first_tick is None:
                    d.first_tick, d.first_values = k, (a, b)
    result.ticks = sorted(ticks)
    return result


def format_comparison(node: str, source: Path, result: Comparison, timing, notes: list[str]) -> str:
    lines = [f"check {node} against {source}: {len(result.ticks)} ticks compared"
             + (f" ({result.ticks[0]}..{result.ticks[-1]})" if result.ticks else "")
             + f", {len(result.diffs)} fields, tolerance {result.tolerance:g}"]
    lines += [f"  note: {n}" for n in notes]
    for topic, ticks in result.missing.items():
        if ticks:
            lines.append(f"  MISSING: {topic}: no output for {len(ticks)} recorded ticks, first tick {ticks[0]} "
                         f"(t = {timing.tick_time(ticks[0]):.3f} s)")
    bad = result.mismatched
    if bad:
        first = bad[0]
        lines.append(f"  MISMATCH: {len(bad)} fields differ by more than {result.tolerance:g}; first divergence at "
                     f"tick {first.first_tick} (t = {timing.tick_time(first.first_tick):.3f} s) in {first.topic} "
                     f"{first.field}")
        lines.append(f"  {'topic':<28} {'field':<34} {'max |diff|':>11} {'first tick':>10}   recorded -> checked")
        for d in bad:
            rec, got = d.first_values
            lines.append(f"  {d.topic:<28} {d.field:<34} {d.max_abs:>11.3e} {d.first_tick:>10}   {rec!r} -> {got!r}")
    elif result.ok:
        worst = max((d.max_abs for d in result.diffs.values()), default=0.0)
        lines.append(f"  MATCH: every field within {result.tolerance:g} (largest difference {worst:.3e}; "
                     f"bit-identical: {'yes' if result.bit_identical else 'no'})")
    return "\n".join(lines)


# -- Running the node -----------------------------------------------------------------------------------

@dataclass
class CheckOutcome:
    code: int
    report: str
    comparison: Comparison | None = None


def _flatten(store, data: bytes, type_name: str) -> dict:
    return flatten_message(store.deserialize_cdr(data, type_name))


def switch_ticks(diagnostics: list[bytes], node: str) -> set[int]:
    """Ticks at which ``node`` reported a law switch in these serialized DiagnosticArray messages."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    ticks = set()
    for data in diagnostics:
        for status in deserialize_message(data, DiagnosticArray).status:
            if status.name == node and status.message == "switch":
                values = {kv.key: kv.value for kv in status.values}
                if values.get("tick", "").lstrip("-").isdigit():
                    ticks.add(int(values["tick"]))
    return ticks


def run_check(node_name: str, path: str | Path, overrides: list[str] = (), tolerance: float = 1e-9,
              idle_timeout_s: float = 20.0, log=print) -> CheckOutcome:
    """Check one node against a recorded run; see the module doc. Raises CheckError/BagError/ParameterError
    for bad input (before any process starts)."""
    from quad_common.shared_params import timing_from_params

    if not (tolerance >= 0 and math.isfinite(tolerance)):
        raise CheckError(f"--tolerance must be a non-negative number, got {tolerance}")
    node = resolve_node(node_name)
    recording = load_recording(path)
    if recording.run_dir is None or not (recording.run_dir / "params.yaml").is_file():
        raise CheckError(f"{recording.source} is not in a run directory with params.yaml: --check needs the run's "
                         f"parameters")
    values = check_parameters(recording.run_dir, node, list(overrides))
    timing = timing_from_params(values)
    inputs, outputs = node_topics(node)
    for t in inputs + outputs:
        if t.name not in recording.topics or recording.topics[t.name].count == 0:
            role = "input" if t in inputs else "output"
            raise CheckError(f"{recording.source}: the bag holds no {t.name} ({role} of {node}); its topics are: "
                             f"{', '.join(sorted(n for n, rt in recording.topics.items() if rt.count))}")
    notes = [recording.note] if recording.note else []
    from quad_recording.bag import _typestore

    store = _typestore()
    output_names = {t.name for t in outputs}
    recorded: dict[str, dict[int, dict]] = {t.name: {} for t in outputs}
    recorded_diagnostics = []
    for topic, log_ns, data in recording.messages:
        if topic in output_names:
            recorded[topic][timing.tick_of_ns(log_ns)] = _flatten(store, data, recording.topics[topic].type_name)
        elif topic == DIAGNOSTICS.name:
            recorded_diagnostics.append(data)
    expected_ticks = sorted(set().union(*(set(by_tick) for by_tick in recorded.values())))
    feed = [m for m in recording.messages if m[0] in {t.name for t in inputs}]

    with tempfile.TemporaryDirectory(prefix="quad-check-") as tmp:
        produced_raw, produced_diagnostics, status = _run_node(node, values, Path(tmp), recording, inputs, outputs,
                                                               feed, expected_ticks, timing, idle_timeout_s, log)
    produced = {name: {timing.tick_of_ns(_stamp(data)): _flatten(store, data, recording.topics[name].type_name)
                       for data in produced_raw[name]} for name in output_names}
    recorded_switches = switch_ticks(recorded_diagnostics, node)
    produced_switches = switch_ticks(produced_diagnostics, node)
    unexplained = sorted(recorded_switches - produced_switches)
    until = unexplained[0] if unexplained else None
    if until is not None:
        notes.append(f"the recorded run switched {node} at tick {until} (t = {timing.tick_time(until):.3f} s) by a "
                     f"runtime parameter change, whose values the bag does not hold: ticks from {until} on are not "
                     f"compared")
    for k in sorted(produced_switches - recorded_switches):
        notes.append(f"the checked node switched at tick {k} (t = {timing.tick_time(k):.3f} s) and the recorded "
                     f"run did not")
    if status:
        notes.append(status)
    comparison = compare_outputs(recorded, produced, tolerance, until)
    report = format_comparison(node, recording.source, comparison, timing, notes)
    if comparison.mismatched:
        code = EXIT_MISMATCH
    elif status or not comparison.ok:
        code = EXIT_INCOMPLETE
    else:
        code = EXIT_MATCH
    return CheckOutcome(code, report, comparison)


def _stamp(data: bytes) -> int:
    from quad_recording.bag import stamp_ns_from_cdr

    return stamp_ns_from_cdr(data)


def _run_node(node, values, tmp: Path, recording: Recording, inputs, outputs, feed, expected_ticks, timing,
              idle_timeout_s, log):
    """Start the node, feed it, collect its outputs. Returns ({topic: [cdr]}, [diagnostics cdr], status) where
    status is '' when every expected tick was answered, else why not."""
    from quad_bringup.dds import allocate_domain_id, applied_environment, graph_environment
    from quad_bringup.graph_run import MODULES
    from quad_bringup.launcher import ProcessGroup
    from quad_common.params import dump_parameter_file

    params_file = tmp / "params.yaml"
    node_values = {**values, "graph.nodes": [node, "recorder"], "graph.summary_dir": str(tmp / "nodes")}
    params_file.write_text(dump_parameter_file({"/**": {"use_sim_time": True}, node: node_values}))
    with allocate_domain_id() as lease, ProcessGroup(tmp / "logs") as group:
        env = graph_environment(int(lease))
        with applied_environment(env):
            import rclpy
            from rclpy.executors import SingleThreadedExecutor
            from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
            from rclpy.signals import SignalHandlerOptions

            from quad_common.message_types import message_class
            from quad_common.topics import to_rclpy_qos

            context = rclpy.Context()
            rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)  # not our argv
            checker = None
            try:
                checker = rclpy.create_node(CHECKER_NODE, context=context)
                produced: dict[str, list[bytes]] = {t.name: [] for t in outputs}
                diagnostics: list[bytes] = []
                keep_all = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL, depth=1)
                for t in outputs:
                    checker.create_subscription(message_class(t.type_name), t.name,
                                                lambda data, _n=t.name: produced[_n].append(data), keep_all, raw=True)
                checker.create_subscription(message_class(DIAGNOSTICS.type_name), DIAGNOSTICS.name,
                                            diagnostics.append, keep_all, raw=True)
                pubs = {t.name: checker.create_publisher(message_class(t.type_name), t.name,
                                                         to_rclpy_qos(recording.topics[t.name].qos))
                        for t in inputs}
                executor = SingleThreadedExecutor(context=context)
                executor.add_node(checker)
                proc = group.start(node, [sys.executable, "-m", MODULES[node], "--ros-args", "--params-file",
                                          str(params_file)], env=env)
                status = _feed(node, group, proc, executor, pubs, produced, diagnostics, feed, expected_ticks,
                               outputs, timing, idle_timeout_s, log)
                # Whatever is still in flight, then stop the node (its outputs are all in by now).
                end = time.monotonic() + 0.2
                while time.monotonic() < end:
                    executor.spin_once(timeout_sec=0.02)
                group.stop(names=[node])
                end = time.monotonic() + 0.3  # its final diagnostics
                while time.monotonic() < end:
                    executor.spin_once(timeout_sec=0.02)
                return produced, diagnostics, status
            finally:
                if checker is not None:
                    checker.destroy_node()
                rclpy.try_shutdown(context=context)


def _is_ready(diagnostics: list[bytes], node: str) -> bool:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    return any(s.name == node and s.message == "ready"
               for data in diagnostics for s in deserialize_message(data, DiagnosticArray).status)


def _feed(node, group, proc, executor, pubs, produced, diagnostics, feed, expected_ticks, outputs, timing,
          idle_timeout_s, log) -> str:
    """The handshake, then the windowed feed until every expected tick is answered. Returns '' or why not."""
    start = time.monotonic()
    startup_s = 60.0
    while not (_is_ready(diagnostics, node) and all(p.get_subscription_count() >= 1 for p in pubs.values())):
        if proc.poll() is not None:
            return f"{node} exited with {proc.returncode} before it was ready: {group.tail(node, 5)}"
        if time.monotonic() - start > startup_s:
            short = [name for name, p in pubs.items() if p.get_subscription_count() < 1]
            return f"{node} was not ready within {startup_s:.0f} s (unmatched inputs: {', '.join(short) or 'none'})"
        executor.spin_once(timeout_sec=0.02)
    log(f"check: {node} is ready; feeding {len(feed)} recorded messages for {len(expected_ticks)} output ticks")
    answered_ticks: set[int] = set()
    counts = {t.name: 0 for t in outputs}
    next_expected = 0  # index into expected_ticks
    i = 0
    last_progress = time.monotonic()
    while next_expected < len(expected_ticks):
        horizon = expected_ticks[next_expected] + WINDOW_TICKS
        while i < len(feed) and timing.tick_of_ns(feed[i][1]) <= horizon:
            topic, _, data = feed[i]
            pubs[topic].publish(data)
            i += 1
        executor.spin_once(timeout_sec=0.01)
        for name, got in produced.items():
            for data in got[counts[name]:]:
                answered_ticks.add(timing.tick_of_ns(_stamp(data)))
            if len(got) != counts[name]:
                counts[name] = len(got)
                last_progress = time.monotonic()
        while next_expected < len(expected_ticks) and expected_ticks[next_expected] in answered_ticks:
            next_expected += 1
        if proc.poll() is not None:
            break
        if time.monotonic() - last_progress > idle_timeout_s:
            break
    if next_expected >= len(expected_ticks):
        return ""
    k = expected_ticks[next_expected]
    why = (f"{node} exited with {proc.returncode}" if proc.poll() is not None
           else f"{node} sent nothing for {idle_timeout_s:g} s")
    return f"{why}: no output for tick {k} (t = {timing.tick_time(k):.3f} s) and after"


def cmd_check(args) -> int:
    """``quad replay --check``: the CLI side."""
    from quad_common.params import ParameterError

    try:
        outcome = run_check(args.check, args.path, args.set, args.tolerance, args.timeout,
                            log=lambda text: print(text, file=sys.stderr, flush=True))
    except (BagError, ParameterError) as err:
        print(f"quad: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # the node's process group is stopped on the way out
        print("quad: check interrupted", file=sys.stderr)
        return EXIT_INCOMPLETE
    print(outcome.report)
    return outcome.code

