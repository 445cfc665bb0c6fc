"""``quad bag export``: a recorded run as CSV or NumPy files (no rclpy needed).
**Export** (:func:`export`) writes

* ``csv``: a directory with
  - ``signals.csv``: one wide table over ticks, one row per plant tick, columns the signal log of
    :func:`quad_recording.bag_signals.signal_log` in the order of ``quad_common.metrics.SIGNALS``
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
"""


from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from quad_recording.bag_info import bag_info
from quad_recording.bag_signals import load_signals, run_context
from quad_recording.bag_tools import BagRef, _check_types, iter_decoded, resolve_bag
from quad_recording.mcap_files import BagError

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
