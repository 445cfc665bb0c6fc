"""Reading MCAP files (https://mcap.dev/spec) for the bag tools: the summary of a complete file, and a
lenient scan of a file whose writer died (``quad bag recover``, ``quad replay`` of a cut bag).

Every complete record is parsed by the ``mcap`` library (records, chunk decompression and CRC). Own code
does two things only, because the library cannot:

* **Framing under truncation.** The library's readers trust each record's announced length: a record
  that runs past the end of a cut file is read short without complaint (``ReadDataStream.read`` returns
  what is there), and a chunk cut short is indistinguishable from a whole one. So the scan reads each
  record's 9-byte opcode and length itself, takes a record only when all its bytes are in the file, and
  parses record contents through a stream that refuses a short read (:class:`_ExactBytes`).
* **A chunk cut short.** Its records cannot be had through the library at all (a chunk is one record;
  the library decompresses and splits only whole ones). When the chunk is uncompressed (the rosbags
  writer compresses nothing), the complete records inside the part that reached the disk are salvaged.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import get_chunk_data_stream

MCAP_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")  # opcode, content length
_FOOTER_BYTES = 1 + 8 + 20 + len(MCAP_MAGIC)  # footer record (3 fields) + closing magic

# What the library's record readers raise on bytes that do not parse.
_PARSE_ERRORS = (McapError, struct.error, UnicodeDecodeError, ValueError)


class BagError(ValueError):
    """A path that is not a usable bag, or a bag that cannot be read; the message says why."""


class _Corrupt(Exception):
    """A record whose content does not parse (caught and reported by the callers)."""


class _ExactBytes(io.BytesIO):
    """A record's content for the library's record readers, refusing a read past its end (the library
    would hand back fewer bytes than the field announced, and parse a damaged record into garbage)."""

    def read(self, n: int | None = -1) -> bytes:
        if n is None or n < 0:
            raise _Corrupt("a field of negative length")
        data = super().read(n)
        if len(data) != n:
            raise _Corrupt(f"field of {n} bytes overruns the record")
        return data


def _stream(content) -> ReadDataStream:
    return ReadDataStream(_ExactBytes(bytes(content)))


def _parse(op: int, content) -> Schema | Channel | Message:
    """One complete Schema, Channel or Message record, parsed by the library."""
    try:
        if op == Opcode.SCHEMA:
            return Schema.read(_stream(content))
        if op == Opcode.CHANNEL:
            return Channel.read(_stream(content))
        return Message.read(_stream(content), len(content))
    except _PARSE_ERRORS as err:
        raise _Corrupt(str(err)) from None


def _split_records(data: memoryview) -> tuple[list[tuple[int, memoryview]], int]:
    """The complete records at the start of ``data`` and the offset where they end."""
    records, pos, n = [], 0, len(data)
    while pos + _RECORD_HEADER.size <= n:
        op, length = _RECORD_HEADER.unpack_from(data, pos)
        end = pos + _RECORD_HEADER.size + length
        if end > n:
            break
        records.append((op, data[pos + _RECORD_HEADER.size:end]))
        pos = end
    return records, pos


@dataclass
class ScanResult:
    """What a lenient pass over an MCAP file found."""

    size: int = 0
    #: Offset just past the last complete record of the data section (the recoverable part).
    valid_end: int = 0
    #: The file holds a Data End record or a footer: the writer finished the data section.
    data_complete: bool = False
    complete_chunks: int = 0
    corrupt_chunks: list[str] = field(default_factory=list)
    #: A chunk cut short at the end of the file: its offset and the bytes it announced and had.
    partial_chunk: dict | None = None
    #: Messages taken from inside ``partial_chunk``, and the bytes of the file they (and the chunk's
    #: header) account for.
    salvaged_messages: int = 0
    salvaged_bytes: int = 0
    #: Messages whose channel record was never seen (it was in a lost chunk).
    orphan_messages: int = 0
    profile: str | None = None
    library: str | None = None


class _Handlers:
    def __init__(self, on_schema, on_channel, on_message):
        self.on_schema, self.on_channel, self.on_message = on_schema, on_channel, on_message
        self.channels: set[int] = set()
        self.orphans = 0

    def inner(self, records: list[tuple[int, memoryview]]) -> int:
        """Parse every record first (a corrupt one rejects its chunk whole), then hand them over;
        returns the number of messages handed over."""
        parsed = [_parse(op, content) for op, content in records
                  if op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE)]
        messages = 0
        for record in parsed:
            if isinstance(record, Schema):
                self.on_schema(record)
            elif isinstance(record, Channel):
                self.channels.add(record.id)
                self.on_channel(record)
            elif record.channel_id in self.channels:
                self.on_message(record.channel_id, record.log_time, record.publish_time, record.data)
                messages += 1
            else:
                self.orphans += 1
        return messages


def _chunk_records(content: bytes) -> list[tuple[int, memoryview]]:
    """The records of one complete chunk: decompressed and CRC-checked by the library."""
    chunk = Chunk.read(_stream(content))
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    data = stream.read(size)
    if len(data) != chunk.uncompressed_size:
        raise _Corrupt(f"chunk holds {len(data)} bytes, announced {chunk.uncompressed_size}")
    records, used = _split_records(memoryview(data))
    if used != len(data):
        raise _Corrupt("chunk ends inside a record")
    return records


def scan_mcap(path: Path, on_schema: Callable[[Schema], None] = lambda s: None,
              on_channel: Callable[[Channel], None] = lambda c: None,
              on_message: Callable[[int, int, int, bytes], None] = lambda cid, log, pub, data: None) -> ScanResult:
    """Read an MCAP file's data section record by record, tolerating a truncated or damaged tail.

    Calls ``on_schema``, ``on_channel`` (the library's Schema and Channel records) and
    ``on_message(channel_id, log_time, publish_time, data)`` in file order for every record of every
    complete chunk (and top-level records), and for the complete records inside a final, cut-short
    uncompressed chunk. A complete chunk that does not parse, decompress or match its CRC is skipped and
    listed in ``corrupt_chunks``. Reading stops at the Data End record, the footer, or the first
    incomplete record.

    Raises:
        BagError: the file cannot be opened or does not start with the MCAP magic.
    """
    result = ScanResult()
    handlers = _Handlers(on_schema, on_channel, on_message)
    try:
        f = path.open("rb")
    except OSError as err:
        raise BagError(f"cannot open {path}: {err.strerror}") from None
    with f:
        result.size = f.seek(0, 2)
        f.seek(0)
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic bytes)")
        pos = result.valid_end = len(MCAP_MAGIC)
        while True:
            head = f.read(_RECORD_HEADER.size)
            if len(head) < _RECORD_HEADER.size:
                break
            op, length = _RECORD_HEADER.unpack(head)
            if op in (Opcode.DATA_END, Opcode.FOOTER):
                result.data_complete = True
                if length <= result.size - pos - _RECORD_HEADER.size:
                    result.valid_end = pos + _RECORD_HEADER.size + length
                break
            if op == 0 or length > result.size - pos - _RECORD_HEADER.size:
                # Cut short (or a garbage length): the tail. Salvage an uncompressed chunk's records.
                if op == Opcode.CHUNK:
                    _salvage_partial_chunk(f, length, pos, result, handlers)
                break
            _scan_record(op, f.read(length), pos, result, handlers)
            pos = result.valid_end = pos + _RECORD_HEADER.size + length
    result.orphan_messages = handlers.orphans
    return result


def _scan_record(op: int, content: bytes, pos: int, result: ScanResult, handlers: _Handlers) -> None:
    """One complete top-level record of the data section."""
    if op == Opcode.HEADER:
        try:
            header = Header.read(_stream(content))
            result.profile, result.library = header.profile, header.library
        except (_Corrupt, *_PARSE_ERRORS):
            pass
    elif op == Opcode.CHUNK:
        try:
            records = _chunk_records(content)
        except Exception as err:  # the library and zstd/lz4 raise many kinds on damaged bytes
            result.corrupt_chunks.append(f"chunk at byte {pos}: {err}")
            return
        try:  # (the handlers' own errors, a BagError of recover's, are not a corrupt chunk: they go up)
            handlers.inner(records)
            result.complete_chunks += 1
        except _Corrupt as err:
            result.corrupt_chunks.append(f"chunk at byte {pos}: {err}")
    elif op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
        try:
            handlers.inner([(op, memoryview(content))])
        except _Corrupt as err:
            result.corrupt_chunks.append(f"record 0x{op:02x} at byte {pos}: {err}")


def _salvage_partial_chunk(f, length: int, pos: int, result: ScanResult, handlers: _Handlers) -> None:
    """The complete records of an uncompressed chunk cut short by the end of the file (own code: see the
    module doc). The chunk's fixed fields are read with the library's primitives from what is there."""
    available = f.read()
    result.partial_chunk = {"offset": pos, "announced_bytes": _RECORD_HEADER.size + length,
                            "present_bytes": _RECORD_HEADER.size + len(available), "compression": None}
    stream = _stream(available)
    try:
        stream.read8(), stream.read8(), stream.read8(), stream.read4()  # message times, size, CRC
        compression = stream.read_prefixed_string()
        result.partial_chunk["compression"] = compression
        announced = stream.read8()
    except (_Corrupt, *_PARSE_ERRORS):
        return
    if compression != "":
        return  # a compressed stream cut short: nothing is salvaged
    start = stream.count
    complete, used = _split_records(memoryview(available)[start:start + announced])
    try:
        result.salvaged_messages = handlers.inner(complete)
    except _Corrupt:
        return  # a record that does not parse: the cut part is damaged, take nothing from it
    if result.salvaged_messages:
        result.salvaged_bytes = _RECORD_HEADER.size + start + used


@dataclass
class McapSummary:
    """The summary section of a complete MCAP file (the library's Schema and Channel records)."""

    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    message_count: int | None  # None: no Statistics record
    start_ns: int | None
    end_ns: int | None
    channel_message_counts: dict[int, int]
    rosbag2_metadata: dict | None  # the embedded "rosbag2" metadata record, parsed
    profile: str | None
    library: str | None


def check_complete(path: Path) -> None:
    """Raise BagError unless ``path`` starts with the MCAP magic and ends with a footer and the magic."""
    try:
        size = path.stat().st_size
        with path.open("rb") as f:
            head = f.read(len(MCAP_MAGIC))
            f.seek(max(0, size - _FOOTER_BYTES))
            tail = f.read(_FOOTER_BYTES)
    except OSError as err:
        raise BagError(f"cannot read {path}: {err.strerror}") from None
    if head != MCAP_MAGIC:
        raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic bytes)")
    ok = (len(tail) == _FOOTER_BYTES and tail.endswith(MCAP_MAGIC) and tail[0] == Opcode.FOOTER
          and _RECORD_HEADER.unpack_from(tail, 0)[1] == 20)
    if not ok:
        raise BagError(f"{path} is truncated or corrupt: it does not end with an MCAP footer ({size} bytes), so "
                       f"its writer did not finish (killed?); `quad bag recover {path}` writes a complete bag "
                       f"from its complete chunks")


def read_summary(path: Path) -> McapSummary:
    """The summary section of a complete MCAP file, read by the mcap library."""
    check_complete(path)
    with path.open("rb") as f:
        reader = SeekingReader(f)
        try:
            header = reader.get_header()
            profile, library = header.profile, header.library
        except (_Corrupt, *_PARSE_ERRORS):
            profile = library = None
        try:
            summary = reader.get_summary()
            metadata = [m for m in reader.iter_metadata() if m.name == "rosbag2"] if summary is not None else []
        except (*_PARSE_ERRORS, OSError) as err:
            raise BagError(f"{path} is corrupt: summary section: {err}") from None
    out = McapSummary({}, {}, None, None, None, {}, None, profile, library)
    if summary is None:
        return out  # no summary section: the caller falls back to a scan
    out.schemas, out.channels = dict(summary.schemas), dict(summary.channels)
    stats = summary.statistics
    if stats is not None:
        out.message_count, out.start_ns, out.end_ns = stats.message_count, stats.message_start_time, \
            stats.message_end_time
        out.channel_message_counts = dict(stats.channel_message_counts)
    if metadata:
        text = metadata[-1].metadata.get("serialized_metadata")
        try:
            out.rosbag2_metadata = yaml.safe_load(text) if text else None
        except yaml.YAMLError:
            out.rosbag2_metadata = None
    return out
