"""Bags in the rosbag2 layout with MCAP storage: write already-serialized CDR, read back for tests and tools.

A bag is a directory holding ``metadata.yaml`` and ``<name>.mcap``, written through
``rosbags.rosbag2.Writer`` so that the layout follows rosbag2 exactly: MCAP profile ``ros2``, schemas
``pkg/msg/Type`` encoded ``ros2msg`` (with every dependency, as rosbag2 writes them), messages
``cdr``, channel metadata ``offered_qos_profiles``, and a ``rosbag2`` metadata record. Bag version 9, as
Jazzy's rosbag2 writes it (rosbag2_storage's metadata_io and yaml.hpp on the jazzy branch): QoS policies by
name (``keep_last``, ``reliable``, ``volatile``, ``automatic``) and ``offered_qos_profiles`` a YAML list in
``metadata.yaml``, ``type_description_hash`` per topic, ``custom_data``, and ``ros_distro: jazzy`` (rosbags
writes ``rosbags`` there; :func:`open_bag_writer` puts the distro in both places). Not written: the MCAP
channel key ``topic_type_hash``, which Jazzy's reader takes when present and does without otherwise.

Log time is the message's own header stamp (simulation time, :func:`stamp_ns_from_cdr`), never the
wall clock, so two runs of the same scenario give the same bag.

**Crash safety.** rosbags keeps the open chunk in memory and writes a chunk only once it exceeds
1 MiB, into a buffered file. :class:`BagWriter` closes chunks at ``chunk_bytes`` (256 KiB by default)
and flushes the file after each one, and :meth:`BagWriter.flush` closes the open chunk on demand (the
recorder calls it once a second). A writer killed with SIGKILL therefore leaves a file whose every
completed chunk is on disk; only the summary section (indexes, statistics) and ``metadata.yaml`` are
missing, which a recover tool can rebuild by reading the chunks in order. Flushing hands the bytes to
the kernel, which survives the death of the process; it is not an fsync (a power cut can lose more).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from quad_common import schemas
from quad_common.cdr import stamp_ns as stamp_ns_from_cdr  # noqa: F401  (the recorder's and tools' name)
from quad_common.topics import BY_NAME, LOCKSTEP_QOS, QosSpec

#: Chunk size at which a chunk is closed and flushed. Smaller loses less at a crash and costs a
#: chunk index entry (about 60 bytes) plus one write per chunk; at 700-byte odometry messages,
#: 256 KiB is about 370 messages.
DEFAULT_CHUNK_BYTES = 256 * 1024
#: rosbag2 metadata version written: what Jazzy's rosbag2 writes (QoS policies by name).
BAG_VERSION = 9
ROS_DISTRO = "jazzy"


def _as_jazzy(metadata_text: str) -> str:
    return re.sub(r"^(\s*)ros_distro: rosbags$", rf"\1ros_distro: {ROS_DISTRO}", metadata_text, flags=re.M)


def open_bag_writer(path: Path):
    """A rosbags rosbag2 writer (MCAP, BAG_VERSION), opened, whose metadata names the distro as rosbag2 does.
    Close it with :func:`close_bag_writer`."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    storage = writer.storage
    storage_close = storage.close
    # The MCAP file's rosbag2 metadata record is written by the storage's close: hand it the distro too.
    storage.close = lambda version, metadata: storage_close(version, _as_jazzy(metadata))
    return writer


def close_bag_writer(writer) -> None:
    """Close a writer of :func:`open_bag_writer`; its metadata.yaml then names the distro."""
    writer.close()
    meta = writer.metapath
    tmp = meta.with_suffix(".yaml.tmp")
    tmp.write_text(_as_jazzy(meta.read_text()))
    tmp.replace(meta)

_INFINITE = (9223372036, 854775807)  # RMW_DURATION_INFINITE as rmw reports it (sec, nsec)


def rosbags_qos(spec: QosSpec):
    """The rosbags ``Qos`` record (what becomes ``offered_qos_profiles``) of a topic's offered QoS.

    Deadline, lifespan and liveliness are the rmw defaults every node of the graph uses: infinite
    durations and automatic liveliness, as rosbag2 itself records them from Fast DDS.
    """
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    infinite = QosTime(*_INFINITE)
    return Qos(
        history=QosHistory.KEEP_ALL if spec.history == "keep_all" else QosHistory.KEEP_LAST,
        depth=spec.depth,
        reliability=QosReliability.RELIABLE if spec.reliability == "reliable" else QosReliability.BEST_EFFORT,
        durability=(QosDurability.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else QosDurability.VOLATILE),
        deadline=infinite,
        lifespan=infinite,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=infinite,
        avoid_ros_namespace_conventions=False,
    )


# rmw's enum values as rosbag2 records them (versions up to 8; later versions write the names).
_HISTORY = {1: "keep_last", 2: "keep_all", "keep_last": "keep_last", "keep_all": "keep_all"}
_RELIABILITY = {1: "reliable", 2: "best_effort", "reliable": "reliable", "best_effort": "best_effort"}
_DURABILITY = {1: "transient_local", 2: "volatile", "transient_local": "transient_local", "volatile": "volatile"}


def qos_from_offered(profiles, default: QosSpec = LOCKSTEP_QOS) -> QosSpec:
    """The QoS to republish a topic with, from the ``offered_qos_profiles`` recorded for it (a list of
    mappings, integer or named enums), the inverse of :func:`rosbags_qos`.

    One offer is taken as it is. Several publishers offering different profiles are merged so that
    every subscriber any of them matched still matches: reliable and transient-local only when every
    offer is, keep-all when any offer is, the deepest keep-last depth. A policy left at the system
    default (0) or unknown takes ``default``'s value; so does a missing or empty list.
    """
    offers = [p for p in profiles or () if isinstance(p, dict)]
    if not offers:
        return default

    def policy(table, key, fallback):
        return [table.get(offer.get(key), fallback) for offer in offers]

    reliabilities = policy(_RELIABILITY, "reliability", default.reliability)
    durabilities = policy(_DURABILITY, "durability", default.durability)
    histories = policy(_HISTORY, "history", default.history)
    depths = [d for d in (offer.get("depth") for offer in offers) if isinstance(d, int) and d > 0]
    return QosSpec(
        reliability="reliable" if all(r == "reliable" for r in reliabilities) else "best_effort",
        durability="transient_local" if all(d == "transient_local" for d in durabilities) else "volatile",
        history="keep_all" if "keep_all" in histories else "keep_last",
        depth=max(depths) if depths else default.depth,
    )


# One type store and one schema text for the recorder and the live bridge (quad_common.schemas).
_typestore = schemas.typestore
_register_installed_type = schemas.register_installed_type


class BagWriter:
    """Writes one bag directory from serialized CDR messages, with per-topic counts.

    Use as a context manager, or call :meth:`close`. ``path`` must not exist yet (rosbags refuses
    to overwrite). Topics are added with :meth:`add_topic` before their first message.
    """

    def __init__(self, path: str | Path, *, chunk_bytes: int = DEFAULT_CHUNK_BYTES):
        if chunk_bytes <= 0:
            raise ValueError("chunk_bytes must be positive")
        self.path = Path(path)
        self.chunk_bytes = int(chunk_bytes)
        self._writer = open_bag_writer(self.path)
        self._storage = self._writer.storage  # the rosbags McapWriter: chunking is steered from here
        self._store = _typestore()
        self._connections: dict[str, Any] = {}
        #: Messages written per topic (in the order topics were added).
        self.counts: dict[str, int] = {}
        #: Messages that are inside completed, flushed chunks, i.e. that survive a SIGKILL.
        self.durable_messages = 0
        self._pending_messages = 0
        self._chunks_seen = 0
        self._closed = False

    # -- writing -----------------------------------------------------------------------------------

    def add_topic(self, name: str, type_name: str | None = None, qos: QosSpec | None = None) -> None:
        """Declare a topic: its ROS type (``pkg/msg/Type``) and the QoS its publisher offers.

        Both default to the entry of ``quad_common.topics`` for ``name``.
        """
        if name in self._connections:
            raise ValueError(f"topic {name} already added")
        known = BY_NAME.get(name)
        if type_name is None or qos is None:
            if known is None:
                raise ValueError(f"topic {name} is not in quad_common.topics: give type_name and qos")
            type_name = type_name or known.type_name
            qos = qos or known.qos
        if type_name not in self._store.fielddefs:
            _register_installed_type(self._store, type_name)
        self._connections[name] = self._writer.add_connection(
            name, type_name, typestore=self._store, serialization_format="cdr",
            offered_qos_profiles=[rosbags_qos(qos)])
        self.counts[name] = 0

    def write_raw(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message, as received: it is not decoded or copied into objects."""
        self._writer.write(self._connections[topic], log_time_ns, data)
        self.counts[topic] += 1
        self._pending_messages += 1
        storage = self._storage
        if storage.chunk.bio.tell() >= self.chunk_bytes:
            storage.close_chunk()
        if len(storage.chunks) != self._chunks_seen:  # closed here or by rosbags' own 1 MiB limit
            self._chunk_done()

    def write_stamped(self, topic: str, data: bytes | memoryview) -> int:
        """:meth:`write_raw` with the message's own stamp as log time; returns that log time."""
        log_time = stamp_ns_from_cdr(data, self._connections[topic].msgtype)
        self.write_raw(topic, log_time, data)
        return log_time

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and hand everything to the kernel."""
        if self._closed:
            return
        if self._storage.chunk.msgs:
            self._storage.close_chunk()
        if len(self._storage.chunks) != self._chunks_seen:
            self._chunk_done()

    def _chunk_done(self) -> None:
        self._storage.bio.flush()
        self._chunks_seen = len(self._storage.chunks)
        self.durable_messages += self._pending_messages
        self._pending_messages = 0

    def close(self) -> None:
        """Write the summary section and ``metadata.yaml`` (idempotent)."""
        if self._closed:
            return
        self._closed = True
        close_bag_writer(self._writer)

    def abort(self) -> None:
        """Stop without a summary or metadata: the file then looks like a crashed recording."""
        if not self._closed:
            self._closed = True
            self._writer.abort()

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    @property
    def mcap_path(self) -> Path:
        return Path(self._storage.path)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # Close even on an exception: every message written so far is worth a complete bag.
        self.close()


# -- reading -----------------------------------------------------------------------------------------

class UndecodableMessage(ValueError):
    """A recorded message whose bytes do not decode as its topic's type (a foreign or broken publisher:
    the recorder stores what was on the bus without decoding it)."""


def read_messages(bag_dir: str | Path, topics: list[str] | None = None,
                  undecodable: dict[str, int] | None = None) -> Iterator[tuple[str, int, Any]]:
    """Yield ``(topic, log_time_ns, message)`` from a bag in log-time order, decoded by rosbags.

    Messages are rosbags dataclasses (fields named as in ROS: ``msg.header.stamp.sec``), decoded with
    the definitions stored in the bag. A message that does not decode raises UndecodableMessage naming
    it, unless ``undecodable`` is given: it is then counted there, per topic, and skipped.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.serde import SerdeError

    with AnyReader([Path(bag_dir)], default_typestore=_typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, log_time, raw in reader.messages(connections=conns):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except (SerdeError, AnyReaderError) as err:  # AnyReader re-raises SerdeError as its own error
                if undecodable is None:
                    raise UndecodableMessage(f"{conn.topic}: the message logged at {log_time} ns ({len(raw)} bytes) "
                                             f"does not decode as {conn.msgtype}: {err}") from None
                undecodable[conn.topic] = undecodable.get(conn.topic, 0) + 1
                continue
            yield conn.topic, log_time, msg


def topic_counts(bag_dir: str | Path) -> dict[str, int]:
    """Messages per topic, as ``metadata.yaml`` of the bag states them.

    Read with libyaml, not by opening the bag with rosbags' Reader: that parses the file with a pure-Python
    YAML library and reads the MCAP index too, 0.1-0.4 s of CPU a call, and every run's report calls this.
    Raises BagError for a bag without readable metadata or without the files it lists."""
    import yaml

    from quad_common.params import load_yaml
    from quad_recording.mcap_files import BagError

    bag_dir = Path(bag_dir)
    meta_path = bag_dir / "metadata.yaml"
    try:
        info = load_yaml(meta_path.read_text())["rosbag2_bagfile_information"]
        listed = info["topics_with_message_count"] or []
        files = info["relative_file_paths"] or []
        counts: dict[str, int] = {}
        for entry in listed:
            topic = entry["topic_metadata"]["name"]
            counts[topic] = counts.get(topic, 0) + int(entry["message_count"])
    except OSError as err:
        raise BagError(f"{meta_path}: cannot be read: {err.strerror or err}") from None
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as err:
        raise BagError(f"{meta_path}: not rosbag2 metadata ({type(err).__name__}: {err})") from None
    missing = [name for name in files if not (bag_dir / name).is_file()]
    if missing:
        raise BagError(f"{bag_dir}: metadata.yaml lists {', '.join(missing)}, which the bag lacks")
    return counts
