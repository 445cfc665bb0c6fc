"""Checks of a fault's own, on what its run left behind: each returns the problems found ([] if fine)."""

from __future__ import annotations

from quad_bringup.faults.injector import expected_rejections
from quad_recording.run_files import read_json


def death(process: str, how: str = "killed by SIGKILL"):
    def check(result, metrics, run_dir):
        deaths = metrics.get("deaths") or []
        if [d["process"] for d in deaths] != [process] or deaths[0]["how"] != how:
            return [f"deaths {deaths}, expected {process} {how}"]
        return []
    return check


def took(nodes: list[str]):
    """The one death took these nodes with it (a container of a layout)."""
    def check(result, metrics, run_dir):
        deaths = metrics.get("deaths") or []
        return [] if deaths and deaths[0].get("nodes") == nodes else [f"deaths {deaths}, expected nodes {nodes}"]
    return check


def failsafe_ran_both_phases(result, metrics, run_dir):
    fs = metrics.get("failsafe") or {}
    if not fs:
        return ["no failsafe record"]
    rate = metrics["ticks"] / metrics["end_time_s"] if metrics.get("end_time_s") else 0.0
    expected = fs["tick"] + round((fs["hold_s"] + fs["hover_s"]) * rate)
    return [] if metrics["ticks"] >= expected - 1 else [f"ticks {metrics['ticks']} < {expected}: the failsafe "
                                                          "did not run through hold and hover"]


def all_of(*checks):
    def check(result, metrics, run_dir):
        return [p for c in checks for p in c(result, metrics, run_dir)]
    return check


def rejected_as_expected():
    """Exactly the rejections one injection causes (expected_rejections: from the topic table, so a node
    that subscribes to a corrupted topic counts without this check changing)."""
    def check(result, metrics, run_dir):
        n = expected_rejections()
        return [] if result.rejected == n else [f"{result.rejected} rejections, expected {n}"]
    return check


def nothing_reached_the_graph(result, metrics, run_dir):
    """An outsider's messages: none received, none recorded, the writer reported."""
    problems = []
    if result.rejected:
        problems.append(f"{result.rejected} foreign messages reached the nodes and were rejected")
    if metrics.get("messages_surplus"):
        problems.append(f"foreign messages in the bag: {metrics['messages_surplus']}")
    if not any(w.get("node") == "_NODE_NAME_UNKNOWN_" for w in metrics.get("foreign_publishers") or []):
        problems.append("the foreign writer was not reported")
    return problems


def tracking_within(limit_m: float):
    def check(result, metrics, run_dir):
        errors = {axis: (metrics.get("tracking") or {}).get(axis, {}).get("max_abs") for axis in ("x", "y", "z")}
        bad = {a: e for a, e in errors.items() if e is None or not e < limit_m}
        return [f"tracking error beyond {limit_m} m: {bad}"] if bad else []
    return check


def stalled(process: str, at_least_s: float):
    def check(result, metrics, run_dir):
        stall = (metrics.get("stalls") or {}).get(process) or {}
        return [] if stall.get("max_s", 0.0) >= at_least_s else [f"{process}'s stall not recorded: {stall}"]
    return check


def shared_memory_off(result, metrics, run_dir):
    info = read_json(run_dir / "run.json") or {}
    return [] if info.get("shared_memory") is False else ["the run did not fall back to UDP"]


def recovered_loss(zero: bool, resumed: str | None = None):
    """The recover report's loss: none (``zero``) or some. ``resumed``: a node the fault had stopped, which quad
    run's stop resumes (SIGCONT) after the recorder's death; what it publishes then (the rest of the tick the
    stop interrupted: one IMU message, measured) no recorder could take, so its topics are not counted."""
    from quad_common.topics import BY_NAME

    def check(result, metrics, run_dir):
        # /diagnostics aside: the nodes report their stall during the quiet period itself.
        data = {t: n for t, n in (result.lost_per_topic or {}).items() if t != "/diagnostics" and n
                and (resumed is None or t not in BY_NAME or BY_NAME[t].publisher != resumed)}
        if zero and (result.lost_per_topic is None or data):
            return [f"messages lost after a quiet flush period: {data or 'not counted'}"]
        if not zero and not result.messages_lost:
            return ["the recover report counts no loss"]
        return []
    return check


def metrics_despite_the_gap(result, metrics, run_dir):
    return [] if "tracking" in metrics else [f"no metrics: {metrics.get('metrics_error')}"]


def bag_counts_match(result, metrics, run_dir):
    problems = []
    for topic, n in (metrics.get("messages") or {}).items():
        if not n.get("not_counted") and n["published"] != n["recorded"]:
            problems.append(f"{topic}: published {n['published']}, recorded {n['recorded']}")
    return problems


def detail_names(word: str):
    def check(result, metrics, run_dir):
        return [] if word in metrics.get("detail", "") else [f"the detail does not name {word}"]
    return check
