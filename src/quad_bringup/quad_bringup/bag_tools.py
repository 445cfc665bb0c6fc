"""Inspect, export and recover recorded runs: ``quad bag info | export | recover`` (no rclpy needed).

**What a path may be.** Every function takes a *run directory* (``runs/<id>/``, whose ``bag/`` is
used), a *bag directory* (rosbag2 layout: ``metadata.yaml`` + ``.mcap``) or an *MCAP file*.
:func:`resolve_bag` decides which, and anything else raises :class:`BagError` naming the problem: not
a bag, a bag directory without ``metadata.yaml`` (a recording that never closed), a truncated or
corrupt MCAP file. When the bag sits in a run directory (``params.yaml`` or ``metrics.json`` beside
it), the run's parameters and metrics are used too.

**Info** (:func:`bag_info`, :func:`format_info`) follows ``ros2 bag info``: the numbers come from
``metadata.yaml`` as rosbag2 reads them (a bare MCAP file: from its summary section, read by the mcap
library, quad_bringup.mcap_files), and they are cross-checked against the MCAP summary; a disagreement is
listed under ``warnings``. Duration is last minus first log time (rosbag2's convention; rosbags'
``end_time`` is one nanosecond past the last message). Times are simulation time: log time is each
message's header stamp.

**Export** (:func:`export`) writes

* ``csv``: a directory with
  - ``signals.csv``: one wide table over ticks, one row per plant tick, columns the signal log of
    :func:`quad_bringup.bag_signals.signal_log` in the order of ``quad_bringup.metrics.SIGNALS``
    (``t`` [s]; state ``x y z`` [m], ``vx vy vz`` [m/s], ``phi theta psi`` [rad] and their rates
    [rad/s]; the reference ``*_d`` with derivatives; the filtered desired angles ``phi_d theta_d``;
    the virtual commands ``vx_cmd vy_cmd vz_cmd`` [m/s^2]; the inputs ``u1`` [N], ``u2 u3`` [N],
    ``u4`` [N m]; the observer's estimate ``d_hat_*`` and the true disturbance ``d_*``). Values are
    written with Python's shortest round-trip repr, so reading them back gives the same floats.
  - ``topics/<topic>.csv`` (``/quad/cmd/wrench`` -> ``quad__cmd__wrench.csv``): every recorded message
    of the topic, one row each: ``log_time_ns`` then every numeric field flattened to a dotted path
    (``pose.pose.position.x``, ``points[0].transforms[0].translation.x``, ``pose.covariance[35]``).
    Strings are left out; a field absent from some messages (a shorter sequence) is empty.
  - ``export.json``: where the data came from (bag, timing, arm length and their source).
* ``npz``: one NumPy archive with the signal log under its signal names (``t``, ``x``, ...), the raw
  per-topic arrays as ``raw/<topic>/<field>`` (``raw/quad/odom/log_time_ns``,
  ``raw/quad/odom/pose.pose.position.x``), and ``meta`` (the ``export.json`` text as a 0-d string).

The signal log needs the run's timing and arm length (the wrench carries ``l u2``, ``l u3``). They
come from the run's ``params.yaml`` when the bag is in a run directory; for a bare bag the tick rate
and the outer rate are inferred from the stamps of ``/quad/odom`` and ``/quad/reference`` and the arm
length is the shipped default of ``config/common.yaml`` (both stated in the export's metadata). A
bag lacking a topic of the signal log still exports its raw topics, with a warning.

**Recover** (:func:`recover`): a recorder killed with SIGKILL leaves an MCAP file with its completed
chunks but no summary section, footer or ``metadata.yaml``. The file is read record by record
(quad_bringup.mcap_files.scan_mcap: the mcap library for every complete record): every complete chunk
is taken, a chunk cut short is salvaged message by message when it is uncompressed (the rosbags writer
compresses nothing), and what follows the last
complete record is the lost tail. The messages are written, unchanged and in file order, into a new
bag (rosbag2 layout, fresh ``metadata.yaml``) at ``<bag>_recovered`` or the given output. Messages the
recorder still held in memory never reached the file; when the run's node summaries
(``nodes/*.json``) are beside the bag their published counts say how many per topic.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.records import Channel, Schema

from quad_bringup.mcap_files import MCAP_MAGIC, BagError, McapSummary, check_complete, read_summary, scan_mcap
from quad_bringup.run_files import SIGNALS_FILE, in_process_run, read_json
from quad_common.params import yaml_error_text
from quad_common.topics import BY_NAME

# -- Finding the bag ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class BagRef:
    """A resolved bag: its directory (None for a bare MCAP file), files and metadata, and its run."""

    given: Path
    bag_dir: Path | None
    mcap_files: tuple[Path, ...]
    metadata: dict | None  # rosbag2_bagfile_information of metadata.yaml
    run_dir: Path | None

    @property
    def reader_path(self) -> Path:
        """What rosbags' AnyReader opens: the bag directory, or the MCAP file itself."""
        return self.bag_dir if self.bag_dir is not None else self.mcap_files[0]

    @property
    def name(self) -> str:
        if self.run_dir is not None and self.bag_dir is not None and self.bag_dir.name == "bag":
            return self.run_dir.name
        return (self.bag_dir or self.mcap_files[0]).name.removesuffix(".mcap")


def _run_dir_of(bag_dir: Path) -> Path | None:
    parent = bag_dir.parent
    return parent if (parent / "params.yaml").is_file() or (parent / "metrics.json").is_file() else None


def _load_metadata(bag_dir: Path) -> dict:
    path = bag_dir / "metadata.yaml"
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise BagError(f"cannot read {path}: {err.strerror}") from None
    except yaml.YAMLError as err:
        raise BagError(f"{path} is not valid YAML: {yaml_error_text(err)}") from None
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{path} is not rosbag2 metadata (no rosbag2_bagfile_information mapping)")
    storage = info.get("storage_identifier")
    if storage != "mcap":
        raise BagError(f"{bag_dir}: storage {storage!r} is not supported (only mcap bags)")
    if info.get("compression_mode"):
        raise BagError(f"{bag_dir}: compressed bags ({info.get('compression_mode')} "
                       f"{info.get('compression_format')}) are not supported")
    if not info.get("relative_file_paths"):
        raise BagError(f"{path} lists no files")
    return info


def resolve_bag(path: str | Path) -> BagRef:
    """Find the bag a user means: a run directory, a bag directory or an MCAP file. See the module doc.

    Raises:
        BagError: no such path, not a bag, missing ``metadata.yaml``, a missing, truncated or corrupt
            MCAP file. The message names the path and the problem.
    """
    given = Path(path)
    if not given.exists():
        raise BagError(f"{given}: no such file or directory")
    if given.is_dir():
        if (given / "metadata.yaml").is_file():
            bag_dir = given
        elif (given / "bag").is_dir():
            return _with_given(resolve_bag(given / "bag"), given)
        elif list(given.glob("*.mcap")):
            raise BagError(f"{given} has an MCAP file but no metadata.yaml: the recording was not closed (the "
                           f"recorder was killed?); `quad bag recover {given}` writes a complete bag from it")
        else:
            raise BagError(f"{given} is not a bag: it holds no metadata.yaml, no .mcap file and no bag/ directory")
        info = _load_metadata(bag_dir)
        files = []
        for rel in info["relative_file_paths"]:
            file = bag_dir / rel
            if not file.is_file():
                raise BagError(f"{bag_dir}: file {rel} listed in metadata.yaml is missing")
            check_complete(file)
            files.append(file)
        return BagRef(given, bag_dir, tuple(files), info, _run_dir_of(bag_dir))
    if given.name == "metadata.yaml":
        return _with_given(resolve_bag(given.parent), given)
    try:
        with given.open("rb") as f:
            magic = f.read(len(MCAP_MAGIC))
    except OSError as err:
        raise BagError(f"cannot read {given}: {err.strerror}") from None
    if magic != MCAP_MAGIC:
        what = "an MCAP file" if given.suffix == ".mcap" else "a bag (neither an MCAP file nor metadata.yaml)"
        raise BagError(f"{given} is not {what}: it does not start with the MCAP magic bytes")
    check_complete(given)
    parent = given.parent
    if (parent / "metadata.yaml").is_file():
        try:
            info = _load_metadata(parent)
        except BagError:
            info = None
        if info is not None and given.name in info["relative_file_paths"]:
            ref = resolve_bag(parent)
            return BagRef(given, ref.bag_dir, ref.mcap_files, ref.metadata, ref.run_dir)
    return BagRef(given, None, (given,), None, _run_dir_of(parent) if parent.name != "" else None)


def _with_given(ref: BagRef, given: Path) -> BagRef:
    return BagRef(given, ref.bag_dir, ref.mcap_files, ref.metadata, ref.run_dir)


# -- The run around a bag ----------------------------------------------------------------------------

def _run_params(run_dir: Path | None) -> dict[str, dict[str, Any]] | None:
    if run_dir is None or not (run_dir / "params.yaml").is_file():
        return None
    from quad_common.params import ParameterError, read_parameter_file

    try:
        return read_parameter_file(run_dir / "params.yaml")
    except ParameterError as err:
        raise BagError(f"the run's params.yaml cannot be used: {err}") from None


def _node_values(params: Mapping[str, Mapping[str, Any]], node: str) -> dict[str, Any]:
    return {**params.get("/**", {}), **params.get(node, {})}


_SHARED_PREFIXES = {"model", "timing", "graph", "mapping", "command_filter"}
_SCHEME_NODES = (("altitude", "altitude_controller"), ("position", "position_controller"),
                 ("attitude", "attitude_controller"), ("observer", "disturbance_observer"))


def describe_scheme(params: Mapping[str, Mapping[str, Any]] | None) -> str | None:
    """The control scheme of a run from its parameters: each controller node's active law (its
    ``controller`` parameter; for a node without one, its law's parameter namespace) with that law's
    string options (its readings of the paper), scheduled law changes, and whether the attitude law
    compensates the observer's estimate."""
    if not params:
        return None
    parts = []
    compensated = (params.get("attitude_controller") or {}).get("use_observer")
    for role, node in _SCHEME_NODES:
        values = params.get(node)
        if not values:
            continue
        active = values.get("controller")
        namespaces: dict[str, list[str]] = {}
        for name, value in values.items():
            prefix, dot, leaf = name.partition(".")
            if not dot or prefix in _SHARED_PREFIXES or (isinstance(active, str) and prefix != active):
                continue
            options = namespaces.setdefault(prefix, [])
            if isinstance(value, str):
                options.append(f"{leaf} {value}")
        if isinstance(active, str):
            namespaces.setdefault(active, [])
        for law, options in namespaces.items():
            text = f"{role} {law.upper()}" + (f" ({', '.join(options)})" if options else "")
            if node == "disturbance_observer" and compensated is not None:
                text += ", compensated" if compensated else ", NOT compensated (attitude_controller.use_observer false)"
            parts.append(text)
        schedule = values.get("schedule")
        if schedule:
            parts.append(f"{role} schedule [{', '.join(map(str, schedule))}]")
    return "; ".join(parts) or None


def _published_counts(run_dir: Path | None) -> dict[str, int] | None:
    if run_dir is None or not (run_dir / "nodes").is_dir():
        return None
    published: dict[str, int] = {}
    for path in sorted((run_dir / "nodes").glob("*.json")):
        for topic, n in ((read_json(path) or {}).get("published") or {}).items():
            published[topic] = published.get(topic, 0) + int(n)
    return published or None


# -- Info ----------------------------------------------------------------------------------------------

def parse_qos_text(text):
    """Offered QoS profiles as recorded: YAML text (an MCAP channel's, and metadata.yaml's before version 9)
    or, from version 9 on in metadata.yaml, the list itself. None when absent or unreadable."""
    if isinstance(text, list):
        return text
    try:
        return yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        return None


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


# -- Reading messages --------------------------------------------------------------------------------

def _reader_errors() -> tuple[type[BaseException], ...]:
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag2 import ReaderError

    return (AnyReaderError, ReaderError, struct.error, KeyError, IndexError, ValueError, EOFError)


def _check_types(ref: BagRef, topics: list[dict]) -> None:
    """Raise BagError for a topic whose type cannot be decoded from the bag (no stored definition and
    not in the rosbags Jazzy store), or a topic of quad_common.topics recorded with another type."""
    from quad_bringup.bag import _typestore

    store = None
    for t in topics:
        expected = BY_NAME.get(t["name"])
        if expected is not None and t["type"] != expected.type_name:
            raise BagError(f"{ref.given}: topic {t['name']} has type {t['type']}, expected {expected.type_name}")
    with_definitions = _stored_definitions(ref)
    for t in topics:
        if t["type"] in with_definitions:
            continue
        store = store or _typestore()
        if t["type"] not in store.fielddefs:
            raise BagError(f"{ref.given}: message type {t['type']} of topic {t['name']} is unknown: the bag "
                           f"stores no definition of it and it is not a ROS 2 Jazzy type")


def _stored_definitions(ref: BagRef) -> set[str]:
    names = set()
    for p in ref.mcap_files:
        s = read_summary(p)
        names |= {sc.name for sc in s.schemas.values() if sc.data and sc.encoding in ("ros2msg", "ros2idl")}
    return names


def iter_decoded(ref: BagRef, topics: list[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """``(topic, log_time_ns, message)`` in log-time order, decoded by rosbags; errors as BagError."""
    from quad_bringup.bag import read_messages

    try:
        yield from read_messages(ref.reader_path, topics)
    except _reader_errors() as err:
        raise BagError(f"cannot read {ref.given}: {type(err).__name__}: {err} (corrupt file?)") from None


def _log_times(ref: BagRef, topics: list[str]) -> dict[str, list[int]]:
    from rosbags.highlevel import AnyReader

    from quad_bringup.bag import _typestore

    out: dict[str, list[int]] = {t: [] for t in topics}
    try:
        with AnyReader([ref.reader_path], default_typestore=_typestore()) as reader:
            conns = [c for c in reader.connections if c.topic in out]
            for conn, log_time, _raw in reader.messages(connections=conns):
                out[conn.topic].append(log_time)
    except _reader_errors() as err:
        raise BagError(f"cannot read {ref.given}: {type(err).__name__}: {err} (corrupt file?)") from None
    return out


# -- The signal log of a bag -------------------------------------------------------------------------

@dataclass
class RunContext:
    """What turning a bag into a signal log needs, and where it came from."""

    ref: BagRef
    timing: Any  # quad_common.shared_params.Timing
    arm_length: float
    realtime: bool
    source: str
    params: dict | None = None
    metrics: dict | None = None
    info: dict | None = None
    plant_ticks: int | None = None  # ticks the plant ran (nodes/plant.json or metrics.json)

    @property
    def label(self) -> str:
        return self.ref.name

    def meta(self) -> dict:
        run = (self.info or {}).get("run") or {}
        return {"bag": str(self.ref.reader_path), "run_dir": str(self.ref.run_dir) if self.ref.run_dir else None,
                "scenario": run.get("scenario"), "scheme": run.get("scheme"),
                "inner_rate_hz": self.timing.inner_rate_hz, "outer_rate_hz": self.timing.outer_rate_hz,
                "arm_length_m": self.arm_length, "mode": "realtime" if self.realtime else "lockstep",
                "parameters_from": self.source}


def run_context(path: str | Path, info: dict | None = None) -> RunContext:
    """Timing and arm length for a bag: the run's params.yaml, else inferred (see the module doc)."""
    from quad_common.shared_params import Timing, timing_from_params

    ref = resolve_bag(path)
    info = info or bag_info(path)
    params = _run_params(ref.run_dir)
    metrics = read_json(ref.run_dir / "metrics.json") if ref.run_dir else None
    if params and ("plant" in params or "/**" in params):
        values = _node_values(params, "plant")
        try:
            timing = timing_from_params(values)
            arm = float(values["model.arm_length"])
        except KeyError as err:
            raise BagError(f"{ref.run_dir / 'params.yaml'} lacks {err.args[0]}") from None
        realtime = values.get("graph.mode") == "realtime"
        plant = read_json(ref.run_dir / "nodes" / "plant.json") or {}
        plant_ticks = plant.get("ticks") or (metrics or {}).get("ticks") or None
        return RunContext(ref, timing, arm, realtime, f"{ref.run_dir / 'params.yaml'}", params, metrics, info,
                          int(plant_ticks) if plant_ticks else None)
    # A bare bag: the tick rate from the odometry stamps, the outer rate from the reference's.
    names = {t["name"] for t in info["topics"]}
    stamp_topics = [t for t in ("/quad/odom", "/clock", "/quad/reference") if t in names]
    times = _log_times(ref, stamp_topics)
    inner_source = next((t for t in ("/quad/odom", "/clock") if len(times.get(t, [])) > 1), None)
    if inner_source is None:
        raise BagError(f"{ref.given}: cannot infer the tick rate (no /quad/odom or /clock with two messages) "
                       f"and no params.yaml beside the bag")
    inner = _rate(times[inner_source])
    outer = _rate(times["/quad/reference"]) if len(times.get("/quad/reference", [])) > 1 else inner
    arm, arm_source = _default_arm_length()
    source = f"inferred: tick rate from {inner_source} stamps, outer rate from /quad/reference; {arm_source}"
    return RunContext(ref, Timing(inner, outer), arm, False, source, None, metrics, info)


def _rate(log_times: list[int]) -> float:
    dt = float(np.median(np.diff(np.asarray(sorted(log_times), dtype=np.int64))))
    if dt <= 0:
        raise BagError("cannot infer a rate: repeated stamps")
    rate = 1e9 / dt
    return float(round(rate, 6))


def _default_arm_length() -> tuple[float, str]:
    from quad_bringup.graph_config import COMMON_FILE, CONFIG_DIR
    from quad_common.params import ParameterError, read_parameter_file

    path = CONFIG_DIR / COMMON_FILE
    try:
        return float(read_parameter_file(path)["/**"]["model.arm_length"]), f"arm length from {path}"
    except (ParameterError, KeyError):
        return 0.25, "arm length 0.25 m (the paper's; config/common.yaml unreadable)"


def _complete_ticks(ref: BagRef, timing) -> int:
    """The number of leading ticks for which every tick-rate topic of the signal log has a message."""
    from quad_bringup.bag_signals import NEEDED
    from quad_common.topics import ACCEL_XY, ACCEL_Z, REFERENCE

    times = _log_times(ref, [t.name for t in NEEDED])
    ticks = None
    for topic in NEEDED:
        have = {timing.tick_of_ns(ns) for ns in times[topic.name]}
        if topic in (REFERENCE, ACCEL_Z, ACCEL_XY):
            if 0 not in have:
                return 0
            continue
        k = 0
        while k in have:
            k += 1
        ticks = k if ticks is None else min(ticks, k)
    return ticks or 0


def load_signals(path: str | Path, context: RunContext | None = None) -> tuple[dict, RunContext]:
    """The signal log of a recorded run (bag_signals.signal_log) and the context it was built with.

    Lockstep runs: every tick from 0 up to the first one that misses a tick-rate message (a recovered
    bag ends where its data ends), and no more than the plant ticked (its ``nodes/plant.json``): the
    attitude controller may answer the final odometry with a command the plant never applied, and
    metrics.json leaves that tick out too. Real-time runs hold missing values, as the metrics of
    ``quad run --realtime`` do.

    Raises:
        BagError: a needed topic is missing or has another type, no complete tick, unreadable data.
    """
    from quad_bringup.bag_signals import NEEDED, IncompleteBag, signal_log

    context = context or run_context(path)
    ref, info = context.ref, context.info
    names = {t["name"]: t for t in info["topics"]}
    missing = [t.name for t in NEEDED if t.name not in names or names[t.name]["count"] == 0]
    if missing:
        raise BagError(f"{ref.given}: no signal log: the bag has no messages on {', '.join(missing)}")
    _check_types(ref, [names[t.name] for t in NEEDED])
    try:
        if context.realtime:
            log = signal_log(ref.reader_path, context.timing, context.arm_length, hold_missing=True)
        else:
            ticks = _complete_ticks(ref, context.timing)
            if ticks == 0:
                raise BagError(f"{ref.given}: no signal log: not one tick with every signal")
            if context.plant_ticks:  # as metrics.json: a command computed after the last tick is not one
                ticks = min(ticks, context.plant_ticks)
            log = signal_log(ref.reader_path, context.timing, context.arm_length, ticks=ticks)
    except BagError:
        raise
    except IncompleteBag as err:
        raise BagError(f"{ref.given}: no signal log: {err}") from None
    except _reader_errors() as err:
        raise BagError(f"cannot read {ref.given}: {type(err).__name__}: {err} (corrupt file?)") from None
    return log, context


# -- Export ------------------------------------------------------------------------------------------

_FIELD_CACHE: dict[type, tuple[str, ...]] = {}


def _fields_of(value) -> tuple[str, ...]:
    import dataclasses

    cls = type(value)
    names = _FIELD_CACHE.get(cls)
    if names is None:
        names = _FIELD_CACHE[cls] = tuple(f.name for f in dataclasses.fields(value))
    return names


def flatten_message(value, prefix: str = "", out: dict | None = None) -> dict[str, float | int]:
    """Every numeric field of a rosbags message as ``dotted.path[index] -> value`` (strings left out;
    integers and booleans as int, the rest as float)."""
    out = {} if out is None else out
    if isinstance(value, float | np.floating):
        out[prefix] = float(value)
    elif isinstance(value, bool | int | np.integer | np.bool_):
        out[prefix] = int(value)
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "biuf":
            for i, v in enumerate(value.ravel().tolist()):
                out[f"{prefix}[{i}]"] = v
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            flatten_message(v, f"{prefix}[{i}]", out)
    elif hasattr(value, "__dataclass_fields__"):
        for name in _fields_of(value):
            flatten_message(getattr(value, name), f"{prefix}.{name}" if prefix else name, out)
    return out


def raw_topic_arrays(ref: BagRef, topics: list[dict]) -> dict[str, dict[str, np.ndarray]]:
    """topic -> {``log_time_ns``: int64 array, field: array}: int64 for an integer field present in every
    message, else float64 (NaN where a message lacks the field)."""
    _check_types(ref, topics)
    rows: dict[str, list[dict]] = {t["name"]: [] for t in topics}
    times: dict[str, list[int]] = {t["name"]: [] for t in topics}
    for topic, log_time, msg in iter_decoded(ref, list(rows)):
        rows[topic].append(flatten_message(msg))
        times[topic].append(log_time)
    out = {}
    for topic, messages in rows.items():
        columns: dict[str, None] = {}
        for row in messages:
            for name in row:
                columns.setdefault(name)
        arrays = {"log_time_ns": np.asarray(times[topic], dtype=np.int64)}
        for name in columns:
            values = [row.get(name, math.nan) for row in messages]
            exact = all(type(v) is int and abs(v) < 2**63 for v in values)  # integers stay integers
            arrays[name] = np.array(values, dtype=np.int64 if exact else float)
        out[topic] = arrays
    return out


def _topic_file(topic: str) -> str:
    return topic.strip("/").replace("/", "__") + ".csv"


def _default_export_path(ref: BagRef, fmt: str) -> Path:
    if ref.run_dir is not None and ref.bag_dir is not None and ref.bag_dir.parent == ref.run_dir \
            and ref.bag_dir.name == "bag":
        base = ref.run_dir / "export"
    else:
        where = ref.bag_dir if ref.bag_dir is not None else ref.mcap_files[0]
        base = where.with_name(f"{where.name.removesuffix('.mcap')}_export")
    return base.with_suffix(".npz") if fmt == "npz" else base


def _write_csv(path: Path, header: list[str], columns: list[np.ndarray]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        n = len(columns[0]) if columns else 0
        lists = [c.tolist() for c in columns]
        for i in range(n):
            writer.writerow([_cell(c[i]) for c in lists])


def _cell(value) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def export(path: str | Path, out: str | Path | None = None, fmt: str = "csv") -> dict:
    """Write a bag's signal log and raw topics as CSV files or one NPZ archive (see the module doc).

    ``out`` defaults to ``<run>/export/`` (csv) or ``<run>/export.npz`` (npz) for a run directory, else
    ``<bag>_export[.npz]`` beside the bag. An existing output is not overwritten.

    Returns a report: ``format``, ``out``, ``files``, ``ticks`` (rows of the signal log, None if it
    could not be built), ``topics`` (messages per topic), ``meta``, ``warnings``.

    Raises:
        BagError: bad input (see :func:`resolve_bag`), an unknown message type, an existing output.
    """
    if fmt not in ("csv", "npz"):
        raise BagError(f"unknown export format {fmt!r} (csv or npz)")
    ref = resolve_bag(path)
    target = Path(out) if out is not None else _default_export_path(ref, fmt)
    if fmt == "npz" and target.suffix != ".npz":
        target = target.with_name(target.name + ".npz")
    if target.exists() and (fmt == "npz" or not target.is_dir() or any(target.iterdir())):
        raise BagError(f"output {target} exists already; choose another -o")
    info = bag_info(path)
    topics = [t for t in info["topics"] if t["count"] > 0]
    _check_types(ref, topics)
    warnings: list[str] = []
    log = None
    context = run_context(path, info)
    try:
        log, context = load_signals(path, context)
    except BagError as err:
        if "no signal log" not in str(err):
            raise
        warnings.append(str(err))
    raw = raw_topic_arrays(ref, topics)
    meta = context.meta()
    meta.update({"format": fmt, "ticks": int(log["t"].size) if log is not None else None,
                 "signals": list(log) if log is not None else [],
                 "topics": {t: int(a["log_time_ns"].size) for t, a in raw.items()}, "warnings": warnings})
    files = []
    if fmt == "csv":
        target.mkdir(parents=True, exist_ok=True)
        if log is not None:
            _write_csv(target / "signals.csv", list(log), list(log.values()))
            files.append(target / "signals.csv")
        (target / "topics").mkdir(exist_ok=True)
        for topic, arrays in raw.items():
            file = target / "topics" / _topic_file(topic)
            _write_csv(file, list(arrays), list(arrays.values()))
            files.append(file)
        (target / "export.json").write_text(json.dumps(meta, indent=2) + "\n")
        files.append(target / "export.json")
    else:
        target.parent.mkdir(parents=True, exist_ok=True)
        arrays = dict(log) if log is not None else {}
        for topic, fields in raw.items():
            for name, values in fields.items():
                arrays[f"raw{topic}/{name}"] = values
        arrays["meta"] = np.array(json.dumps(meta))
        tmp = target.with_name(f".{target.name}.tmp.npz")
        np.savez_compressed(tmp, **arrays)
        tmp.replace(target)
        files.append(target)
    return {"format": fmt, "out": str(target), "files": [str(f) for f in files], "ticks": meta["ticks"],
            "topics": meta["topics"], "meta": meta, "warnings": warnings}


# -- Recover -----------------------------------------------------------------------------------------

def _recover_input(path: Path) -> tuple[Path, Path | None]:
    """(the MCAP file to recover, the bag directory it belongs to or None)."""
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if path.is_dir():
        if (path / "bag").is_dir() and not list(path.glob("*.mcap")):
            return _recover_input(path / "bag")
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagError(f"{path} is not a bag: it holds no .mcap file")
        if len(files) > 1:
            raise BagError(f"{path} holds {len(files)} MCAP files; give the one to recover")
        return files[0], path
    with path.open("rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic bytes)")
    parent = path.parent
    is_bag_dir = (parent / "metadata.yaml").is_file() or path.stem == parent.name
    return path, parent if is_bag_dir else None


def _connection_for(writer, channel: Channel, schema: Schema | None, jazzy):
    """Add the channel to the new bag with its stored definition (or the Jazzy one), hash and QoS."""
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    type_name = schema.name if schema is not None else None
    if type_name is None:
        raise BagError(f"channel {channel.topic} has no schema: its message type is unknown")
    store = get_typestore(Stores.EMPTY)
    text = schema.data.decode("utf-8", errors="replace") if schema.data else ""
    try:
        if text and schema.encoding == "ros2msg":
            store.register(get_types_from_msg(text, type_name))
            msgdef = text
        elif text and schema.encoding == "ros2idl":
            sep = "=" * 80 + "\n"
            for part in text.split(sep)[1:] if text.startswith(sep + "IDL: ") else [text]:
                store.register(get_types_from_idl(part.split("\n", 1)[1] if part.startswith("IDL: ") else part))
            msgdef = text
        elif type_name in jazzy.fielddefs:
            store, msgdef = jazzy, jazzy.generate_msgdef(type_name, ros_version=2)[0]
        else:
            raise BagError(f"message type {type_name} of topic {channel.topic} is unknown: the file stores no "
                           f"definition of it (schema encoding {schema.encoding!r}) and it is not a ROS 2 Jazzy type")
        rihs01 = store.hash_rihs01(type_name)
    except BagError:
        raise
    except Exception as err:  # rosbags' parser errors are of several kinds
        raise BagError(f"the stored definition of {type_name} (topic {channel.topic}) does not parse: {err}") from None
    try:
        qos = parse_qos(channel.metadata.get("offered_qos_profiles", ""))
    except Exception:
        qos = []
    return writer.add_connection(channel.topic, type_name, msgdef=msgdef, rihs01=rihs01,
                                 serialization_format=channel.message_encoding or "cdr", offered_qos_profiles=qos)


def recover(bag_or_mcap: str | Path, output: str | Path | None = None) -> dict:
    """Rebuild a complete bag from an MCAP file whose writer died (see the module doc).

    Returns a report: ``input``, ``output``, ``input_complete`` (the file had its data end or footer),
    ``file_bytes``, ``recovered_bytes`` (the data section up to the last complete record),
    ``tail_bytes`` (the incomplete tail after it), ``salvaged_messages`` and ``salvaged_bytes`` (taken
    from a cut-short chunk in that tail), ``lost_bytes`` (tail bytes that gave no message),
    ``missing_bytes`` (what the cut chunk announced but the file does not hold), ``chunks`` (complete,
    corrupt: skipped), ``corrupt`` (why), ``partial_chunk``, ``orphan_messages`` (their channel
    record was lost), ``messages`` (recovered per topic), ``total``, ``start_ns``, ``end_ns``, and
    ``lost_messages`` (published minus recovered per topic, when the run's node summaries say how many
    were published; else None: messages the writer held in memory leave no trace in the file).

    Raises:
        BagError: not an MCAP file, an existing output, nothing recoverable, an unknown message type.
    """
    from quad_bringup.bag import _typestore, close_bag_writer, open_bag_writer

    src = Path(bag_or_mcap)
    mcap_path, bag_dir = _recover_input(src)
    base = bag_dir if bag_dir is not None else mcap_path.with_suffix("")
    target = Path(output) if output is not None else base.with_name(f"{base.name}_recovered")
    if target.exists():
        raise BagError(f"output {target} exists already; choose another -o")
    if target.resolve() == (bag_dir.resolve() if bag_dir else None):
        raise BagError("the output must differ from the input bag")
    jazzy = _typestore()
    schemas: dict[int, Schema] = {}
    channel_conn: dict[int, Any] = {}
    by_key: dict[tuple, Any] = {}
    counts: dict[str, int] = {}
    times: list[int] = [2**63 - 1, -1]
    writer = open_bag_writer(target)
    finished = False
    try:
        def on_channel(channel: Channel) -> None:
            if channel.id in channel_conn:
                return
            key = (channel.topic, channel.schema_id, channel.message_encoding,
                   channel.metadata.get("offered_qos_profiles", ""))
            conn = by_key.get(key)
            if conn is None:
                conn = by_key[key] = _connection_for(writer, channel, schemas.get(channel.schema_id), jazzy)
            channel_conn[channel.id] = conn
            counts.setdefault(channel.topic, 0)

        def on_message(cid: int, log_time: int, _publish: int, data: bytes) -> None:
            conn = channel_conn[cid]
            writer.write(conn, log_time, data)
            counts[conn.topic] += 1
            times[0] = min(times[0], log_time)
            times[1] = max(times[1], log_time)

        scan = scan_mcap(mcap_path, on_schema=lambda s: schemas.setdefault(s.id, s), on_channel=on_channel,
                         on_message=on_message)
        total = sum(counts.values())
        if total == 0:
            raise BagError(f"{mcap_path}: nothing to recover: no complete chunk with messages "
                           f"({scan.size} bytes; the writer died before its first flush?)")
        # Relative to the new bag, so the pair can move together (no machine path in the metadata).
        writer.set_custom_data("recovered_from", os.path.relpath(mcap_path.resolve(), target.resolve()))
        close_bag_writer(writer)
        finished = True
    finally:
        if not finished:
            try:
                writer.abort()
            except Exception:
                pass
            shutil.rmtree(target, ignore_errors=True)
    # The node summaries of the run (nodes/*.json beside the bag) say what was published.
    published = _published_counts(bag_dir.parent) if bag_dir is not None else None
    lost = None
    if published is not None:
        lost = {t: max(0, published.get(t, 0) - counts.get(t, 0)) for t in sorted(set(published) | set(counts))}
    tail = 0 if scan.data_complete else scan.size - scan.valid_end
    report = {
        "input": str(mcap_path), "output": str(target), "input_complete": scan.data_complete,
        "file_bytes": scan.size, "recovered_bytes": scan.valid_end,
        "tail_bytes": tail, "salvaged_bytes": scan.salvaged_bytes, "lost_bytes": tail - scan.salvaged_bytes,
        "missing_bytes": (scan.partial_chunk["announced_bytes"] - scan.partial_chunk["present_bytes"]
                          if scan.partial_chunk else 0),
        "chunks": {"complete": scan.complete_chunks, "corrupt": len(scan.corrupt_chunks)},
        "corrupt": scan.corrupt_chunks, "partial_chunk": scan.partial_chunk,
        "salvaged_messages": scan.salvaged_messages, "orphan_messages": scan.orphan_messages,
        "messages": counts, "total": total, "start_ns": times[0], "end_ns": times[1], "lost_messages": lost,
    }
    return report


def format_recover_report(report: Mapping) -> str:
    label = 19
    lines = [f"{'Recovered:':<{label}}{report['input']}", f"{'Into:':<{label}}{report['output']}"]
    state = ("complete (had its data end / footer)" if report["input_complete"]
             else "incomplete (no data end, summary or footer: its writer died)")
    lines.append(f"{'Input file:':<{label}}{report['file_bytes']} bytes, {state}")
    lines.append(f"{'Chunks:':<{label}}{report['chunks']['complete']} complete, {report['chunks']['corrupt']} corrupt "
                 f"(skipped)")
    lines.append(f"{'Incomplete tail:':<{label}}{report['tail_bytes']} bytes after byte {report['recovered_bytes']}")
    partial = report.get("partial_chunk")
    if partial:
        lines.append(f"{'Cut chunk:':<{label}}at byte {partial['offset']}: {partial['present_bytes']} of "
                     f"{partial['announced_bytes']} bytes in the file ({report['missing_bytes']} never written); "
                     f"{report['salvaged_messages']} complete messages salvaged from it")
    lines.append(f"{'Lost bytes:':<{label}}{report['lost_bytes']} (tail bytes that held no complete message)")
    for why in report.get("corrupt") or []:
        lines.append(f"{'Corrupt, skipped:':<{label}}{why}")
    if report.get("orphan_messages"):
        lines.append(f"{'Orphans:':<{label}}{report['orphan_messages']} messages whose channel was lost")
    lines.append(f"{'Messages:':<{label}}{report['total']} recovered, "
                 f"{_seconds(report['start_ns'])} .. {_seconds(report['end_ns'])} s sim time")
    rows = []
    lost = report.get("lost_messages")
    for topic, n in report["messages"].items():
        row = f"Topic: {topic} | Recovered: {n}"
        if lost is not None:
            row += f" | Lost: {lost.get(topic, 0)}"
        rows.append(row)
    lines.append(f"{'Topic information:':<{label}}" + ("\n" + " " * label).join(rows))
    if lost is None:
        lines.append(f"{'Lost messages:':<{label}}unknown (no node summaries beside the bag); messages the "
                     f"recorder held in memory never reached the file")
    else:
        lines.append(f"{'Lost messages:':<{label}}{sum(lost.values())} (published by the nodes, not in the file)")
    return "\n".join(lines)
