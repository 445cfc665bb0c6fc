"""The exit-status rule of a run: one table of end statuses, one table of findings, one function.

A run ends with a *status* (why it stopped: ``completed``, a limit, a lost node, ...; ``metrics.json:
exit_status``) and may carry *findings* (what went wrong on the way: a process died, messages were
lost, a foreign writer showed up, inputs were rejected, ...). :func:`judge` turns both into the run's
verdict and the process exit code of ``quad run``:

* exit 0 only for a status whose row says ``ok`` (``completed``) and no finding at all;
* exit 3 for any other end, and for any finding (the reasons list every one);
* exit 2 and 5 are the launcher's (bad input, nothing started; the recorder did not start) and never
  come from here.

Both tables are data, so a new status or a new check is one more row. A *metrics verdict* is a function
of the computed metrics that may replace ``completed`` by a status of its own (for example a tracking
verdict such as ``tracking_lost``): :data:`METRIC_VERDICTS` holds them, in order, and the first that
answers wins. No ROS, no other quad_bringup module: every tool can use it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

EXIT_OK = 0
EXIT_BAD_INPUT = 2  # bad input or a launcher error: the run did not start (or was refused)
EXIT_RUN_FAILED = 3  # the run ended otherwise than completed, or with findings
EXIT_NOT_STARTED = 5  # the recorder (or the container) did not start


@dataclass(frozen=True)
class Status:
    """One end status. ``name`` is exact, or a family prefix ending in ``:`` or ``_`` (``node_exited:``
    matches ``node_exited:plant``)."""

    name: str
    meaning: str
    ok: bool = False

    def matches(self, status: str) -> bool:
        return status == self.name or (self.name[-1] in ":_" and status.startswith(self.name))


STATUSES: tuple[Status, ...] = (
    Status("completed", "the plant ran all duration_s x inner_rate ticks", ok=True),
    Status("tracking_lost", "completed, but an axis's error left its graph.tracking.* bound after the settling "
           "window (the axis and the time are in detail and tracking_verdict)"),
    Status("non_finite_state", "the plant's state became NaN or infinite"),
    Status("tilt_limit", "tilt beyond plant.limits.max_tilt_rad"),
    Status("position_limit", "x, y or z beyond plant.limits.max_abs_position_m in magnitude"),
    Status("rate_limit", "an Euler rate beyond plant.limits.max_rate_rad_s"),
    Status("speed_limit", "speed beyond plant.limits.max_speed_m_s"),
    Status("non_finite_command", "in-process only: a law returned a non-finite command"),
    Status("startup_timeout", "the graph did not connect within graph.startup_timeout_s"),
    Status("input_timeout", "the plant got no first command within graph.input_timeout_s"),
    Status("node_lost", "failsafe: no command within the plant's deadline, or (real time) an input of a "
           "controller went stale; the suspect is named"),
    Status("input_rejected", "failsafe: graph.rejection_limit messages in a row of one input were rejected "
           "(implausible or undecodable); its publisher is named"),
    Status("law_failed", "failsafe: a node's law gave graph.rejection_limit non-finite outputs (or "
           "arithmetic errors) in a row; the node is named"),
    Status("node_exited:", "a node's process exited before the plant ticked, or the plant did not end the "
           "run within its failsafe budget after the node died"),
    Status("plant_lost", "the plant process was killed by a signal"),
    Status("plant_stopped", "the plant was stopped by a signal quad run did not send"),
    Status("plant_exit_", "the plant exited with this code without writing its summary"),
    Status("recorder_lost", "the recorder was killed; its completed chunks recover with quad bag recover"),
    Status("recorder_failed", "the recorder stopped on an error it wrote into recorder.json (a full disk)"),
    Status("recorder_stopped", "the recorder was stopped by a signal quad run did not send; the bag is "
           "closed but ends early"),
    Status("container_exit_", "layout composed (--compose): the container exited and no node reported a status"),
    Status("interrupted", "quad run got SIGINT, SIGTERM or SIGHUP; the graph was stopped cleanly"),
    Status("run_dir_lost", "the run directory disappeared while the graph ran"),
    Status("graph_hung", "quad run's backstop: the plant did not start ticking, or got no CPU time, for longer "
           "than the nodes' own deadlines allow (processes that could not run: a livelock, a hang, all stopped)"),
)


def status_row(status: str) -> Status | None:
    """The table row of a status (None for a status no row knows: it is not ok)."""
    return next((row for row in STATUSES if row.matches(status)), None)


def _count(value) -> int:
    """Total of a count, a {key: count} mapping or a {key: {key: count}} mapping; the length of a list."""
    if isinstance(value, Mapping):
        return sum(_count(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return len(value)
    return int(value or 0)


@dataclass(frozen=True)
class Finding:
    """Something that went wrong in a run, read from ``metrics.json``: ``reason(result)`` returns one line
    naming it, or None when absent. A finding that ``fails`` makes the exit code 3; one that does not is a
    note (it is said, and it comes with a failing status or finding when it matters)."""

    key: str
    meaning: str
    reason: Callable[[Mapping], str | None]
    fails: bool = True


def _deaths(result):
    deaths = result.get("deaths") or []
    return ("died: " + ", ".join(f"{d['process']} ({d['how']}{_taken(d)})" for d in deaths)) if deaths else None


def _taken(death) -> str:
    """'; nodes plant, recorder' for a process that held other nodes than its name (a container)."""
    nodes = [n for n in death.get("nodes") or () if n != death["process"]]
    return f"; nodes {', '.join(nodes)}" if nodes else ""


def _deadline_misses(result):
    d = result.get("deadlines") or {}
    return (f"{d['misses']} of {d['ticks']} ticks over {d['threshold_s'] * 1e3:g} ms late against the wall clock "
            f"(worst {d['max_lateness_s'] * 1e3:.2f} ms)") if d.get("paced") and d.get("misses") else None


def _lost(result):
    lost = result.get("messages_lost")
    return f"{lost} messages published but not recorded" if lost else None


def _surplus(result):
    surplus = result.get("messages_surplus") or {}
    return (f"{_count(surplus)} recorded messages no graph node published ("
            + ", ".join(f"{t}: {n}" for t, n in surplus.items()) + ")") if surplus else None


def _foreign(result):
    writers = result.get("foreign_publishers") or []
    return ("writers the topic table does not name: "
            + ", ".join(sorted({f"{w['node']} on {w['topic']}" for w in writers}))) if writers else None


def _counted(key: str, what: str):
    def reason(result):
        n = _count(result.get(key))
        return f"{n} {what}" if n else None
    return reason


def _metrics_error(result):
    return f"metrics not computed: {result['metrics_error']}" if result.get("metrics_error") else None


FINDINGS: tuple[Finding, ...] = (
    Finding("deaths", "processes that died while the graph ran: a signal, or an exit code no node ends with",
            _deaths),
    Finding("messages_lost", "messages the nodes published that the bag does not hold", _lost),
    Finding("messages_surplus", "messages the bag holds beyond what the graph's nodes published (per topic)",
            _surplus),
    Finding("foreign_publishers", "writers on a graph topic that the topic table does not name", _foreign),
    Finding("rejected_inputs", "input messages the nodes rejected as implausible or undecodable",
            _counted("rejected_inputs", "input messages rejected")),
    # A note: in lockstep the graph's own messages are never that far ahead unless a node stopped (the
    # plant then ticks on in its failsafe, past the stalled gates), and foreign ones come with findings
    # of their own.
    Finding("dropped_inputs", "input messages stamped beyond a tick gate's horizon, dropped (a note)",
            _counted("dropped_inputs", "input messages dropped (stamped too far ahead)"), fails=False),
    Finding("stalls", "processes that did not run for a while (stopped, starved), named (a note)",
            lambda r: ("did not run for a while: " + ", ".join(
                f"{name} ({s['max_s']:g} s)" for name, s in (r.get("stalls") or {}).items())) if r.get("stalls")
            else None, fails=False),
    # A note: real time only (a lockstep tick that overran its period says how the layout would do paced);
    # a miss is a fact about the machine's load, not a wrong result.
    Finding("deadlines", "real time: plant ticks later than graph.deadline_miss_s against the wall clock (a note)",
            _deadline_misses, fails=False),
    Finding("law_failures", "ticks on which a law returned a non-finite value or raised",
            _counted("law_failures", "law outputs that were not finite")),
    Finding("undecodable_messages", "recorded messages whose bytes do not decode (left out of the metrics)",
            _counted("undecodable_messages", "recorded messages that do not decode")),
    Finding("metrics_error", "the metrics could not be computed from the bag", _metrics_error),
    # A note: the allocation sent a defined command instead (a non-finite law output also counts as a law
    # failure, above); negative thrust demands are a law's right at the edge of its envelope.
    Finding("infeasible_commands", "commands the control allocation had to replace (non-finite) or raise "
            "(negative thrust), a note", _counted("infeasible_commands", "commands replaced or raised by the "
                                                   "allocation"), fails=False),
)

def _tracking(result):
    """``tracking_lost`` when the metrics' tracking verdict (quad_common.metrics) found a lost axis."""
    return "tracking_lost" if result.get("tracking_verdict") else None


#: Functions of the result (metrics included) that may replace ``completed`` by a status of their own
#: (a row of STATUSES): the first one that returns a name wins.
METRIC_VERDICTS: tuple[Callable[[Mapping], str | None], ...] = (_tracking,)


@dataclass(frozen=True)
class Verdict:
    status: str
    exit_code: int
    reasons: tuple[str, ...]  # one line per failing finding, and the status's own when it is not ok
    findings: tuple[str, ...]  # the keys of the failing findings present
    notes: tuple[str, ...] = ()  # one line per note

    @property
    def ok(self) -> bool:
        return self.exit_code == EXIT_OK

    def as_dict(self) -> dict:
        return {"ok": self.ok, "exit_code": self.exit_code, "reasons": list(self.reasons),
                "findings": list(self.findings), "notes": list(self.notes)}


def judge(result: Mapping) -> Verdict:
    """The verdict of a run from its ``metrics.json`` contents (``exit_status`` and the finding keys)."""
    status = result.get("exit_status", "unknown")
    if status_row(status) is not None and status_row(status).ok:
        for verdict in METRIC_VERDICTS:
            replaced = verdict(result)
            if replaced:
                status = replaced
                break
    row = status_row(status)
    reasons, present = [], []
    if row is None or not row.ok:
        detail = result.get("detail") or (row.meaning if row is not None else "an unknown status")
        reasons.append(f"status {status}: {detail}")
    notes = []
    for finding in FINDINGS:
        reason = finding.reason(result)
        if reason and finding.fails:
            reasons.append(reason)
            present.append(finding.key)
        elif reason:
            notes.append(reason)
    ok = row is not None and row.ok and not present
    return Verdict(status, EXIT_OK if ok else EXIT_RUN_FAILED, tuple(reasons), tuple(present), tuple(notes))


def markdown_tables() -> str:
    """The status and finding tables, for the README and docs/faults.md."""
    rows = ["| status | exit | meaning |", "|---|---|---|"]
    for s in STATUSES:
        name = f"`{s.name}<name>`" if s.name.endswith(":") else f"`{s.name}<code>`" if s.name.endswith("_") \
            else f"`{s.name}`"
        rows.append(f"| {name} | {EXIT_OK if s.ok else EXIT_RUN_FAILED} | {s.meaning.replace('|', '/')} |")
    rows += ["", "| finding (`metrics.json` key) | meaning |", "|---|---|"]
    rows += [f"| `{f.key}` | {f.meaning.replace('|', '/')} |" for f in FINDINGS]
    return "\n".join(rows)
