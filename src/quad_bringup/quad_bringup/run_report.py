"""The report of a graph run (quad_bringup.graph_run): ``metrics.json`` from the nodes' exit summaries,
recorder.json and the bag (messages published and recorded, deaths, stalls, the metrics and tracking
verdict of the bag's signal log), and the summary quad run prints.
"""

from __future__ import annotations

import sys
from pathlib import Path

from quad_bringup.graph_config import NODES, active_controllers
from quad_bringup.layouts import Layout
from quad_bringup.run_request import RunRequest
from quad_bringup.run_status import judge
from quad_common.metrics import TrackingBounds, compute_metrics, metrics_table, tracked_status, tracking_verdict
from quad_common.shared_params import model_from_params
from quad_common.topics import ALL_TOPICS
from quad_common.validation import Bounds
from quad_recording.bag import topic_counts
from quad_recording.bag_signals import IncompleteBag, signal_log
from quad_recording.recorder_node import read_summary
from quad_recording.run_files import read_json, write_json

#: The graph nodes (graph_config.NODES) by name, and the module each one's own process runs.
MODULES = {spec.name: spec.module for spec in NODES}


def _death_sim_time(nodes: list[str], summaries: dict, timing) -> float | None:
    """Simulation time the graph had reached when the process of ``nodes`` died: for nodes other than the
    plant, the tick the plant's failsafe started at (the first tick the graph could not complete), else the
    plant's end; with the plant, the last tick any surviving node completed."""
    plant = summaries.get("plant") or {}
    if "plant" not in nodes:
        if plant.get("failsafe"):
            return plant["failsafe"]["time_s"]
        return plant.get("end_time_s")
    ticks = [s.get("last_tick", -1) for n, s in summaries.items() if s and n not in nodes]
    return timing.tick_time(max(ticks)) if ticks and max(ticks) >= 0 else None


def _publishers_of(topic_name: str) -> set[str]:
    """The graph nodes that publish a topic, per the topic table (``*``: every node)."""
    topic = next(t for t in ALL_TOPICS if t.name == topic_name)
    return set(MODULES) if topic.publisher == "*" else {topic.publisher}


def _message_accounts(summaries: dict, counts: dict, unaccounted: set[str]) -> tuple[dict, int, dict]:
    """Per topic published (the nodes' summaries) and recorded (the bag); the shortfall, and the surplus
    per topic (recorded beyond what the graph published: a writer the graph does not know about). Topics
    of a publisher that wrote no summary (it died) are listed but not counted either way."""
    published: dict[str, int] = {}
    for summary in summaries.values():
        for topic, n in (summary or {}).get("published", {}).items():
            published[topic] = published.get(topic, 0) + n
    messages = {topic: {"published": published.get(topic, 0), "recorded": counts.get(topic, 0)}
                for topic in sorted(set(published) | set(counts))}
    lost, surplus = 0, {}
    known = {t.name for t in ALL_TOPICS}
    for topic, n in messages.items():
        if topic in known and _publishers_of(topic) & unaccounted:
            n["not_counted"] = True
            continue
        lost += max(0, n["published"] - n["recorded"])
        if n["recorded"] > n["published"]:
            surplus[topic] = n["recorded"] - n["published"]
    return messages, lost, surplus


def _collected(summaries: dict, recorder: dict | None, key: str) -> list:
    """A list every node's summary (and recorder.json) may hold, merged without repeats."""
    out, seen = [], set()
    for source in [*summaries.values(), recorder or {}]:
        for item in (source or {}).get(key) or []:
            ident = repr(sorted(item.items())) if isinstance(item, dict) else repr(item)
            if ident not in seen:
                seen.add(ident)
                out.append(item)
    return out


def report_run(run_dir, config, timing, status, detail, exit_codes, wall_total, tick_start, request: RunRequest,
               layout: Layout, deaths=()) -> int:
    """Write the graph run's ``metrics.json`` from the node summaries, recorder.json and the bag, print its
    summary, and return the exit code of run_status.judge."""
    nodes_dir = run_dir / "nodes"
    summaries = {p.stem: read_json(p) for p in sorted(nodes_dir.glob("*.json"))}
    recorder = None
    try:
        recorder = read_summary(run_dir / "bag")
    except (OSError, ValueError):
        pass
    bag_dir = run_dir / "bag"
    result = {"mode": "graph", "composed": layout.composed, "layout": layout.describe(), "scenario": request.scenario,
              "scheme": request.scheme, "controllers": active_controllers(config), "exit_status": status,
              "detail": detail, "wall_time_s": wall_total, "exit_codes": exit_codes}
    counts = _account_messages(result, summaries, bag_dir)
    _account_nodes(result, summaries, recorder, timing, deaths)
    metrics = _bag_metrics(result, config, timing, bag_dir, status, summaries.get("plant") or {}) if counts else None
    verdict = judge(result)
    result["exit_status"] = verdict.status
    result["verdict"] = verdict.as_dict()
    try:
        write_json(run_dir / "metrics.json", result)
    except OSError as err:
        print(f"quad: error: cannot write {run_dir / 'metrics.json'}: {err.strerror}", file=sys.stderr)
    if not request.quiet:
        print(file=sys.stderr)
    _print_report(result, verdict, metrics, detail, wall_total, run_dir)
    return verdict.exit_code


def _account_messages(result: dict, summaries: dict, bag_dir: Path) -> dict:
    """``messages`` (published and recorded per topic), ``messages_lost`` and what could not be counted, into
    ``result``; returns the bag's per-topic counts (empty when the bag cannot be read)."""
    try:
        counts = topic_counts(bag_dir)
    except Exception as err:  # a bag that cannot be read is reported, not raised
        counts, result["bag_error"] = {}, f"{type(err).__name__}: {err}"
    # A process that died wrote no summary: what it published is unknown, so its topics are not in the count.
    unaccounted = {n for n in MODULES if not summaries.get(n)}
    result["messages"], result["messages_lost"], surplus = _message_accounts(summaries, counts, unaccounted)
    if surplus:
        result["messages_surplus"] = surplus
    if "bag_error" in result:  # nothing could be counted: not "everything lost"
        result["messages_lost"] = None
        result["messages_lost_note"] = f"the bag has no index; count after: quad bag recover {bag_dir}"
    result["unaccounted_publishers"] = sorted(unaccounted)
    return counts


def _account_nodes(result: dict, summaries: dict, recorder: dict | None, timing, deaths) -> None:
    """What the nodes' summaries say: rejected and dropped inputs, law failures, foreign publishers, stalls,
    the plant's failsafe, deadlines and end, the deaths, the recorder's own summary."""
    result["rejected_inputs"] = {name: s["rejected"] for name, s in summaries.items() if s and s.get("rejected")}
    dropped = {name: s["dropped"] for name, s in summaries.items() if s and s.get("dropped")}
    if dropped:
        result["dropped_inputs"] = dropped
    law_failures = {name: s["law_failures"] for name, s in summaries.items() if s and s.get("law_failures")}
    if law_failures:
        result["law_failures"] = law_failures
    foreign = _collected(summaries, recorder, "foreign_publishers")
    if foreign:
        result["foreign_publishers"] = foreign
    stalls = {name: s["stalls"] for name, s in [*summaries.items(), ("recorder", recorder)] if s and s.get("stalls")}
    if stalls:  # a process that did not run for a while (SIGSTOP, starved): named, not a failure by itself
        result["stalls"] = stalls
    # Commands the allocation had to replace (non-finite) or raise (negative thrust): never sent as they were.
    result["infeasible_commands"] = (summaries.get("attitude_controller") or {}).get("infeasible_commands", 0)
    plant = summaries.get("plant") or {}
    result["failsafe"] = plant.get("failsafe")
    if plant.get("command_gap_max_s") is not None:  # real time: how close the commands came to the deadline
        result["command_gap_max_s"] = plant["command_gap_max_s"]
    result["deadlines"] = plant.get("deadlines")  # how late the plant's ticks ran (quad_common.deadlines)
    result["deaths"] = [dict(d, sim_time_s=_death_sim_time(d["nodes"], summaries, timing)) for d in deaths]
    end_time = plant.get("end_time_s", 0.0)
    result["end_time_s"] = end_time
    result["ticks"] = plant.get("ticks", 0)
    result["run_wall_time_s"] = plant.get("run_wall_time_s")
    if plant.get("run_wall_time_s"):
        result["real_time_factor"] = end_time / plant["run_wall_time_s"]
    result["recorder"] = recorder


def _bag_metrics(result: dict, config, timing, bag_dir: Path, status: str, plant: dict) -> dict | None:
    """The metrics and tracking verdict of the bag's signal log, into ``result`` (or ``metrics_error``).
    Lockstep: first without holding missing values (a complete bag), then holding them."""
    metrics = None
    realtime = config.node("plant")["graph.mode"] == "realtime"
    for hold in ((True,) if realtime else (False, True)):
        try:
            undecodable: dict[str, int] = {}
            log = signal_log(bag_dir, timing, model_from_params(config.node("plant")).arm_length,
                             ticks=plant.get("ticks") or None, hold_missing=hold, drop_unrecorded=hold,
                             realtime=realtime, bounds=Bounds.from_params(config.node("plant")),
                             undecodable=undecodable)
            if undecodable:  # recorded from a foreign or broken publisher; left out of the signals
                result["undecodable_messages"] = undecodable
            if log["t"].size:
                plant_values = config.node("plant")
                bounds = TrackingBounds.from_params(plant_values)
                metrics = compute_metrics(log, bounds.settle_s, rotor_speed_max=plant_values["model.rotor_speed_max"])
                result.update(metrics)
                # The tracking verdict: a run that completed but lost the reference (exit code 3).
                result["tracking_verdict"] = tracking_verdict(log, bounds)
                status, lost = tracked_status(status, result["tracking_verdict"])
                if lost:
                    result["exit_status"], result["detail"] = status, lost
                if hold and not realtime:
                    result["metrics_note"] = ("the bag misses messages of some ticks (see messages_lost): the "
                                              "metrics and the tracking verdict leave out the ticks whose state, "
                                              "attitude setpoint or reference was not recorded and hold the "
                                              "other signals' last values")
            result.pop("metrics_error", None)
            break
        except IncompleteBag as err:
            result["metrics_error"] = str(err)
        except Exception as err:  # metrics are a by-product: metrics.json must still be written
            result["metrics_error"] = f"{type(err).__name__}: {err}"
            break
    return metrics


def _print_report(result: dict, verdict, metrics: dict | None, detail: str, wall_total: float, run_dir: Path) -> None:
    if metrics is not None:
        print(metrics_table(metrics))
    rtf = result.get("real_time_factor")
    print(f"status {verdict.status} at t = {result['end_time_s']:.3f} s" + (f" ({detail})" if detail else "") +
          (f"; real-time factor {rtf:.2f}" if rtf else "") + f"; wall {wall_total:.1f} s including start-up")
    deadlines = result["deadlines"]
    if deadlines and deadlines["ticks"]:
        print(f"deadline misses ({'real time' if deadlines['paced'] else 'lockstep round trips'}): "
              f"{deadlines['misses']} of {deadlines['ticks']} ticks over {deadlines['threshold_s'] * 1e3:g} ms late; "
              f"worst {deadlines['max_lateness_s'] * 1e3:.3f} ms, p99 {deadlines['p99_lateness_s'] * 1e3:.3f} ms")
    for death in result["deaths"]:
        t = death["sim_time_s"]
        took = [n for n in death.get("nodes", ()) if n != death["process"]]
        print(f"process {death['process']} {death['how']} {death['wall_s']:.1f} s after start"
              + (f", at simulation time {t:.3f} s" if t is not None else "")
              + (f", taking {', '.join(took)} with it" if took else ""))
    print(f"messages lost: {result['messages_lost'] if result['messages_lost'] is not None else 'unknown'}"
          + (f" (not counted: {', '.join(result['unaccounted_publishers'])} died without a summary)"
             if result["unaccounted_publishers"] else "") + f"; wrote {run_dir}")
    for reason in verdict.reasons[1 if verdict.reasons and verdict.reasons[0].startswith("status ") else 0:]:
        print(f"finding: {reason}")
    for note in verdict.notes:
        print(f"note: {note}")
