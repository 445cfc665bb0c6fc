"""``quad bag recover``: a complete bag from an MCAP file whose writer died (no rclpy needed).
**Recover** (:func:`recover`): a recorder killed with SIGKILL leaves an MCAP file with its completed
chunks but no summary section, footer or ``metadata.yaml``. The file is read record by record
(quad_recording.mcap_files.scan_mcap: the mcap library for every complete record): every complete chunk
is taken, a chunk cut short is salvaged message by message when it is uncompressed (the rosbags writer
compresses nothing), and what follows the last
complete record is the lost tail. The messages are written, unchanged and in file order, into a new
bag (rosbag2 layout, fresh ``metadata.yaml``) at ``<bag>_recovered`` or the given output. Messages the
recorder still held in memory never reached the file; when the run's node summaries
(``nodes/*.json``) are beside the bag their published counts say how many per topic.
"""


from __future__ import annotations

import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mcap.records import Channel, Schema

from quad_recording.bag_info import _seconds
from quad_recording.bag_tools import _published_counts
from quad_recording.mcap_files import MCAP_MAGIC, BagError, scan_mcap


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
    from quad_recording.bag import _typestore, close_bag_writer, open_bag_writer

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
