"""``quad bag info``: what a recorded run holds (no rclpy needed).
**Info** (:func:`bag_info`, :func:`format_info`) follows ``ros2 bag info``: the numbers come from
``metadata.yaml`` as rosbag2 reads them (a bare MCAP file: from its summary section, read by the mcap
library, quad_recording.mcap_files), and they are cross-checked against the MCAP summary; a disagreement is
listed under ``warnings``. Duration is last minus first log time (rosbag2's convention; rosbags'
``end_time`` is one nanosecond past the last message). Times are simulation time: log time is each
message's header stamp.
"""


from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from mcap.records import Channel

from quad_recording.bag_tools import BagRef, _run_params, describe_scheme, parse_qos_text, resolve_bag
from quad_recording.mcap_files import BagError, McapSummary, read_summary, scan_mcap
from quad_recording.run_files import SIGNALS_FILE, in_process_run, read_json


def in_process_info(run_dir: Path) -> dict:
    """bag_info's answer for an in-process run: no bag, its signal log and the run."""
    signals = run_dir / SIGNALS_FILE
    run = _run_info(BagRef(run_dir, None, (), None, run_dir))
    try:
        with np.load(signals, allow_pickle=False) as data:
            t = np.asarray(data["t"]) if "t" in data.files else np.zeros(0)
    except (OSError, ValueError):
        t = None
    return {"path": str(run_dir), "bag": False, "signals": signals.name if signals.is_file() else None,
            "ticks": None if t is None else int(t.size),
            "duration_s": float(t[-1] - t[0]) if t is not None and t.size > 1 else None, "run": run,
            "warnings": [] if t is not None else [f"{signals} is missing or unreadable"]}


def bag_info(path: str | Path) -> dict:
    """What ``ros2 bag info`` reports, plus the run around the bag; see the module doc.

    Keys: ``path``, ``bag_dir``, ``files`` (path, size, message_count), ``size_bytes``, ``storage_identifier``,
    ``ros_distro``, ``version``, ``duration_ns``, ``start_ns``, ``end_ns``, ``message_count``, ``topics``
    (name, type, count, serialization_format, type_description_hash, offered_qos_profiles), ``source``
    (``metadata.yaml`` or ``mcap summary``), ``warnings``, and ``run`` (None outside a run directory:
    run_dir, scenario, scheme, exit_status, detail, ticks, end_time_s, messages_lost, real_time_factor,
    rmse, observer_rmse, control_rms).
    """
    run_dir = in_process_run(path)
    if run_dir is not None:
        return in_process_info(run_dir)
    ref = resolve_bag(path)
    summaries = [read_summary(p) for p in ref.mcap_files]
    warnings: list[str] = []
    for file, s in zip(ref.mcap_files, summaries):
        if s.profile != "ros2":
            warnings.append(f"{file.name}: MCAP profile {s.profile!r}, not 'ros2'")
    stats = [_summary_counts(p, s) for p, s in zip(ref.mcap_files, summaries)]
    files = [{"path": p.name, "size": p.stat().st_size, "message_count": st["message_count"]}
             for p, st in zip(ref.mcap_files, stats)]
    if ref.metadata is not None:
        md = ref.metadata
        start = int(md["starting_time"]["nanoseconds_since_epoch"])
        duration = int(md["duration"]["nanoseconds"])
        topics = []
        for entry in md.get("topics_with_message_count") or []:
            tm = entry["topic_metadata"]
            topics.append({"name": tm["name"], "type": tm["type"], "count": int(entry["message_count"]),
                           "serialization_format": tm.get("serialization_format", ""),
                           "type_description_hash": tm.get("type_description_hash", ""),
                           "offered_qos_profiles": parse_qos_text(tm.get("offered_qos_profiles"))})
        info = {"message_count": int(md["message_count"]), "start_ns": start, "duration_ns": duration,
                "end_ns": start + duration, "storage_identifier": md["storage_identifier"],
                "ros_distro": md.get("ros_distro"), "version": md.get("version"), "topics": topics,
                "source": "metadata.yaml"}
        # Cross-check against the MCAP files' own summaries.
        total = sum(st["message_count"] for st in stats)
        if total != info["message_count"]:
            warnings.append(f"metadata.yaml says {info['message_count']} messages, the MCAP summary {total}")
        from_mcap: dict[str, int] = {}
        for st in stats:
            for topic, n in st["per_topic"].items():
                from_mcap[topic] = from_mcap.get(topic, 0) + n
        for t in topics:
            if from_mcap.get(t["name"], 0) != t["count"]:
                warnings.append(f"{t['name']}: metadata.yaml says {t['count']} messages, the MCAP summary "
                                f"{from_mcap.get(t['name'], 0)}")
        starts = [st["start_ns"] for st in stats if st["start_ns"] is not None]
        ends = [st["end_ns"] for st in stats if st["end_ns"] is not None]
        if starts and (min(starts) != start or max(ends) != start + duration):
            warnings.append(f"metadata.yaml spans [{start}, {start + duration}] ns, the MCAP summary "
                            f"[{min(starts)}, {max(ends)}] ns")
    else:
        (s,), (st,) = summaries, stats
        md = s.rosbag2_metadata or {}
        known = {e["topic_metadata"]["name"]: e["topic_metadata"] for e in md.get("topics_with_message_count") or []}
        topics = []
        for topic, n in st["per_topic"].items():
            channel = next(c for c in s.channels.values() if c.topic == topic)
            schema = s.schemas.get(channel.schema_id)
            tm = known.get(topic, {})
            topics.append({"name": topic, "type": schema.name if schema else tm.get("type", ""), "count": n,
                           "serialization_format": channel.message_encoding,
                           "type_description_hash": tm.get("type_description_hash", ""),
                           "offered_qos_profiles": parse_qos_text(channel.metadata.get("offered_qos_profiles"))})
        start = st["start_ns"] or 0
        end = st["end_ns"] if st["end_ns"] is not None else start
        info = {"message_count": st["message_count"], "start_ns": start, "duration_ns": end - start,
                "end_ns": end, "storage_identifier": "mcap", "ros_distro": md.get("ros_distro"),
                "version": md.get("version"), "topics": topics, "source": "mcap summary"}
    info.update({"path": str(ref.given), "bag_dir": str(ref.bag_dir) if ref.bag_dir else None, "files": files,
                 "size_bytes": sum(f["size"] for f in files), "warnings": warnings, "run": _run_info(ref)})
    return info


def _summary_counts(path: Path, s: McapSummary) -> dict:
    """Message counts of one MCAP file from its Statistics record, or by a scan when it has none."""
    per_channel: dict[int, int]
    if s.message_count is not None:
        per_channel, count, start, end = dict(s.channel_message_counts), s.message_count, s.start_ns, s.end_ns
        if count == 0:
            start = end = None
    else:
        per_channel, times = {}, []
        channels: dict[int, Channel] = {}

        def on_message(cid, log_time, _pub, _data):
            per_channel[cid] = per_channel.get(cid, 0) + 1
            times.append(log_time)

        scan_mcap(path, on_channel=lambda c: channels.setdefault(c.id, c), on_message=on_message)
        for cid, ch in channels.items():
            s.channels.setdefault(cid, ch)
        count, start, end = len(times), (min(times) if times else None), (max(times) if times else None)
    per_topic: dict[str, int] = {}
    for cid, ch in sorted(s.channels.items()):
        per_topic[ch.topic] = per_topic.get(ch.topic, 0) + per_channel.get(cid, 0)
    return {"message_count": count, "start_ns": start, "end_ns": end, "per_topic": per_topic}


def _run_info(ref: BagRef) -> dict | None:
    if ref.run_dir is None:
        return None
    metrics = read_json(ref.run_dir / "metrics.json") or {}
    try:
        params = _run_params(ref.run_dir)
    except BagError:
        params = None
    run = {"run_dir": str(ref.run_dir), "scenario": metrics.get("scenario"), "scheme": describe_scheme(params)}
    for key in ("mode", "exit_status", "detail", "ticks", "end_time_s", "messages_lost", "real_time_factor"):
        run[key] = metrics.get(key)
    run["rmse"] = {axis: m.get("rmse") for axis, m in (metrics.get("tracking") or {}).items()}
    run["observer_rmse"] = {axis: m.get("rmse") for axis, m in (metrics.get("observer") or {}).items()}
    run["control_rms"] = {u: m.get("rms") for u, m in (metrics.get("control") or {}).items()}
    run["settle_window_s"] = metrics.get("settle_window_s")
    if not metrics:
        run["note"] = "no metrics.json"
    return run


def format_size(size: int) -> str:
    """A byte count as rosbag2 prints it (``4.0 MiB``)."""
    value, index = float(size), 0
    units = ("B", "KiB", "MiB", "GiB", "TiB")
    while value >= 1024 and index < len(units) - 1:
        value /= 1024
        index += 1
    return f"{value:.{0 if index == 0 else 1}f} {units[index]}"


def _seconds(ns: int) -> str:
    sign = "-" if ns < 0 else ""
    sec, nsec = divmod(abs(ns), 1_000_000_000)
    return f"{sign}{sec}.{nsec:09d}"


def _fmt(value, spec=".4g") -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def format_info(info: Mapping) -> str:
    """``ros2 bag info``'s layout, times in simulation seconds (and nanoseconds), then the run."""
    label = 19
    if info.get("bag") is False:  # an in-process run
        lines = [f"{'In-process run:':<{label}}no bag; the signal log is {info.get('signals') or 'missing'}",
                 f"{'Signal log:':<{label}}{info.get('ticks')} ticks, {_fmt(info.get('duration_s'), '.3f')} s"]
    else:
        lines = _bag_lines(info, label)
    lines += _run_lines(info.get("run"), label)
    for w in info.get("warnings") or []:
        lines.append(f"{'Warning:':<{label}}{w}")
    return "\n".join(lines)


def _bag_lines(info: Mapping, label: int) -> list[str]:
    lines = [
        f"{'Files:':<{label}}" + ("\n" + " " * label).join(f["path"] for f in info["files"]),
        f"{'Bag size:':<{label}}{format_size(info['size_bytes'])}",
        f"{'Storage id:':<{label}}{info['storage_identifier']}",
        f"{'ROS Distro:':<{label}}{info.get('ros_distro') or 'unknown'}",
        f"{'Duration:':<{label}}{_seconds(info['duration_ns'])}s",
        f"{'Start:':<{label}}{_seconds(info['start_ns'])} s sim time ({info['start_ns']} ns)",
        f"{'End:':<{label}}{_seconds(info['end_ns'])} s sim time ({info['end_ns']} ns)",
        f"{'Messages:':<{label}}{info['message_count']}",
    ]
    topics = [f"Topic: {t['name']} | Type: {t['type']} | Count: {t['count']} | "
              f"Serialization Format: {t['serialization_format']}" for t in info["topics"]]
    lines.append(f"{'Topic information:':<{label}}" + ("\n" + " " * label).join(topics))
    lines.append(f"{'Service:':<{label}}0")
    return lines


def _run_lines(run: Mapping | None, label: int) -> list[str]:
    lines = []
    if run:
        lines.append(f"{'Run:':<{label}}{run['run_dir']}")
        lines.append(f"{'Scenario:':<{label}}{run.get('scenario') or 'unknown'}")
        if run.get("scheme"):
            lines.append(f"{'Scheme:':<{label}}{run['scheme']}")
        if run.get("exit_status"):
            status = run["exit_status"] + (f" ({run['detail']})" if run.get("detail") else "")
            extra = [f"t_end {_fmt(run.get('end_time_s'), '.3f')} s", f"ticks {run.get('ticks')}"]
            if run.get("mode") != "in-process":
                extra.append(f"messages lost {run.get('messages_lost')}")
            if run.get("real_time_factor"):
                extra.append(f"real-time factor {run['real_time_factor']:.2f}")
            lines.append(f"{'Exit status:':<{label}}{status}; " + ", ".join(extra))
        if run.get("rmse"):
            after = f" (t >= {run['settle_window_s']} s)" if run.get("settle_window_s") is not None else ""
            lines.append(f"{'Tracking RMSE:':<{label}}" + ", ".join(f"{a} {_fmt(v)}" for a, v in run["rmse"].items())
                         + after)
        if run.get("observer_rmse"):
            lines.append(f"{'Observer RMSE:':<{label}}"
                         + ", ".join(f"{a} {_fmt(v)}" for a, v in run["observer_rmse"].items()))
        if run.get("control_rms"):
            lines.append(f"{'Control RMS:':<{label}}"
                         + ", ".join(f"{u} {_fmt(v)}" for u, v in run["control_rms"].items()))
        if run.get("note"):
            lines.append(f"{'Note:':<{label}}{run['note']}")
    return lines
