"""Finding and reading recorded runs, for ``quad bag info | export | recover`` (quad_recording.bag_info,
bag_export, bag_recover) and ``quad plot`` (no rclpy needed).

**What a path may be.** Every function takes a *run directory* (``runs/<id>/``, whose ``bag/`` is
used), a *bag directory* (rosbag2 layout: ``metadata.yaml`` + ``.mcap``) or an *MCAP file*.
:func:`resolve_bag` decides which, and anything else raises :class:`BagError` naming the problem: not
a bag, a bag directory without ``metadata.yaml`` (a recording that never closed), a truncated or
corrupt MCAP file. When the bag sits in a run directory (``params.yaml`` or ``metrics.json`` beside
it), the run's parameters and metrics are used too.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from quad_common.params import yaml_error_text
from quad_common.topics import BY_NAME
from quad_recording.mcap_files import MCAP_MAGIC, BagError, check_complete, read_summary
from quad_recording.run_files import read_json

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


def parse_qos_text(text):
    """Offered QoS profiles as recorded: YAML text (an MCAP channel's, and metadata.yaml's before version 9)
    or, from version 9 on in metadata.yaml, the list itself. None when absent or unreadable."""
    if isinstance(text, list):
        return text
    try:
        return yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        return None


# -- Reading messages --------------------------------------------------------------------------------

def _reader_errors() -> tuple[type[BaseException], ...]:
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag2 import ReaderError

    return (AnyReaderError, ReaderError, struct.error, KeyError, IndexError, ValueError, EOFError)


def _check_types(ref: BagRef, topics: list[dict]) -> None:
    """Raise BagError for a topic whose type cannot be decoded from the bag (no stored definition and
    not in the rosbags Jazzy store), or a topic of quad_common.topics recorded with another type."""
    from quad_recording.bag import _typestore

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
    from quad_recording.bag import read_messages

    try:
        yield from read_messages(ref.reader_path, topics)
    except _reader_errors() as err:
        raise BagError(f"cannot read {ref.given}: {type(err).__name__}: {err} (corrupt file?)") from None


def _log_times(ref: BagRef, topics: list[str]) -> dict[str, list[int]]:
    from rosbags.highlevel import AnyReader

    from quad_recording.bag import _typestore

    out: dict[str, list[int]] = {t: [] for t in topics}
    try:
        with AnyReader([ref.reader_path], default_typestore=_typestore()) as reader:
            conns = [c for c in reader.connections if c.topic in out]
            for conn, log_time, _raw in reader.messages(connections=conns):
                out[conn.topic].append(log_time)
    except _reader_errors() as err:
        raise BagError(f"cannot read {ref.given}: {type(err).__name__}: {err} (corrupt file?)") from None
    return out
