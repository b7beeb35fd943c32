"""MCAP file access for the bag reader: summary, tolerant scan, chunk decompression, indexes.

A complete file is opened from its summary (``mcap.reader.SeekingReader.get_summary``, summary CRC
checked). A file without footer (the writer was killed) or with a damaged summary is, when
``tolerant``, scanned record by record from the start: every chunk whose record is complete,
decompresses to its stated size and matches its CRC is kept; the scan stops at the first record
that runs past the end of the file or has an impossible opcode. Nothing is kept in memory but the
chunk positions and their (log time, offset) message indexes.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import BinaryIO

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Metadata, Schema

from ._errors import BagError
from ._mcap_writer import CHUNK_HEAD, MAGIC, RECORD_HEAD

_FOOTER_SIZE = 1 + 8 + 20
#: what parsing a damaged record raises (mcap's EndOfFile is an McapError; UnicodeDecodeError a ValueError)
RECORD_ERRORS = (ValueError, struct.error, EOFError, McapError)
_KNOWN_OPCODES = frozenset(range(0x01, 0x10))


@dataclass
class ChunkRef:
    """Where a chunk is and what it holds (``index``: channel id -> (n, 2) uint64 of log time and
    record offset in the decompressed chunk; filled lazily for complete files)."""

    offset: int
    start_ns: int
    end_ns: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    data_offset: int
    crc: int
    index_offset: int = 0
    index_length: int = 0
    index: dict[int, np.ndarray] | None = None
    channels: frozenset[int] | None = None  # channels with messages in the chunk, if known

    def holds(self, channel_ids) -> bool:
        """False only when the chunk is known to hold none of ``channel_ids``."""
        known = self.channels if self.index is None else frozenset(self.index)
        return known is None or not known.isdisjoint(channel_ids)


@dataclass
class McapContents:
    """What an MCAP file holds, as far as it could be read."""

    path: Path
    file_size: int
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[ChunkRef] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    channel_counts: dict[int, int] = field(default_factory=dict)
    complete: bool = False
    problems: list[str] = field(default_factory=list)
    good_end: int = 0
    unchunked_messages: int = 0


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    # Each codec is imported when a chunk uses it (an optional dependency of mcap as well).
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    if compression == "":
        return data
    raise ValueError(f"unsupported chunk compression {compression!r}")


def read_chunk(f: BinaryIO, ref: ChunkRef, path: Path) -> bytes:
    """The decompressed records of a chunk (BagError if short, undecodable or CRC-mismatched)."""
    f.seek(ref.data_offset)
    data = f.read(ref.compressed_size)
    where = f"{path}: chunk at offset {ref.offset}"
    if len(data) != ref.compressed_size:
        raise BagError(f"{where} is truncated")
    try:
        raw = _decompress(data, ref.compression, ref.uncompressed_size)
    except Exception as exc:  # zstd/lz4 raise their own error types
        raise BagError(f"{where} does not decompress ({ref.compression}): {exc}") from None
    if len(raw) != ref.uncompressed_size:
        raise BagError(f"{where}: {len(raw)} bytes after decompression, "
                       f"expected {ref.uncompressed_size}")
    if ref.crc and zlib.crc32(raw) != ref.crc:
        raise BagError(f"{where}: CRC mismatch (corrupt data)")
    return raw


def scan_chunk_records(raw: bytes, contents: McapContents) -> dict[int, np.ndarray]:
    """Walk the records inside a chunk; returns its message index, adds schemas/channels."""
    pos, end = 0, len(raw)
    pairs: dict[int, list[int]] = {}
    while pos < end:
        if pos + 9 > end:
            raise ValueError(f"record header cut at chunk offset {pos}")
        opcode, length = RECORD_HEAD.unpack_from(raw, pos)
        body_start, body_end = pos + 9, pos + 9 + length
        if body_end > end:
            raise ValueError(f"record at chunk offset {pos} runs past the chunk")
        if opcode == 0x05:
            if length < 22:
                raise ValueError(f"message record at chunk offset {pos} is too short")
            channel_id, = struct.unpack_from("<H", raw, body_start)
            log_time, = struct.unpack_from("<Q", raw, body_start + 6)
            pairs.setdefault(channel_id, []).extend((log_time, pos))
        elif opcode == 0x03:
            schema = Schema.read(ReadDataStream(BytesIO(raw[body_start:body_end])))
            contents.schemas.setdefault(schema.id, schema)
        elif opcode == 0x04:
            channel = Channel.read(ReadDataStream(BytesIO(raw[body_start:body_end])))
            contents.channels.setdefault(channel.id, channel)
        pos = body_end
    return {cid: np.array(v, dtype=np.uint64).reshape(-1, 2) for cid, v in pairs.items()}


def parse_message_indexes(region: bytes) -> dict[int, np.ndarray]:
    """Message Index records (opcode 0x07) -> channel id -> (n, 2) uint64 (log time, offset)."""
    out: dict[int, np.ndarray] = {}
    pos = 0
    while pos + 9 <= len(region):
        opcode, length = RECORD_HEAD.unpack_from(region, pos)
        if opcode == 0x07 and pos + 15 <= len(region):
            channel_id, nbytes = struct.unpack_from("<HI", region, pos + 9)
            count = 2 * (min(nbytes, len(region) - pos - 15) // 16)  # a damaged length: the whole pairs there
            pairs = np.frombuffer(region, dtype="<u8", count=count, offset=pos + 15)
            out[channel_id] = pairs.reshape(-1, 2)
        pos += 9 + length
    return out


def chunk_index(f: BinaryIO, ref: ChunkRef, raw: bytes | None, path: Path) -> dict[int, np.ndarray]:
    """The chunk's message index (from its Message Index records, else by walking the chunk)."""
    if ref.index is None:
        if ref.index_length:
            f.seek(ref.index_offset)
            ref.index = parse_message_indexes(f.read(ref.index_length))
        else:
            raw = read_chunk(f, ref, path) if raw is None else raw
            ref.index = scan_chunk_records(raw, McapContents(path, 0))
    return ref.index


def _read_header(f: BinaryIO, contents: McapContents) -> int:
    head = f.read(8)
    if len(head) < 8 or head != MAGIC:
        raise BagError(f"{contents.path}: not an MCAP file (bad magic bytes)")
    rec = f.read(9)
    if len(rec) < 9:
        raise BagError(f"{contents.path}: truncated: no MCAP header record")
    opcode, length = RECORD_HEAD.unpack(rec)
    body = f.read(length) if opcode == 0x01 and length < 1 << 20 else b""
    if opcode != 0x01 or len(body) != length:
        raise BagError(f"{contents.path}: corrupt: the first record is not an MCAP header")
    stream = ReadDataStream(BytesIO(body))
    try:
        contents.profile = stream.read_prefixed_string()
        contents.library = stream.read_prefixed_string()
    except RECORD_ERRORS as exc:
        raise BagError(f"{contents.path}: corrupt: the MCAP header record is unreadable ({exc})") from None
    return 17 + length


def _open_complete(f: BinaryIO, contents: McapContents) -> bool:
    """Read the summary of a complete file; False when there is no usable footer/summary."""
    size = contents.file_size
    unfinished = "no valid MCAP footer at the end of the file (writer did not finish)"
    if size < 8 + 9 + _FOOTER_SIZE + 8:
        contents.problems.append(unfinished)
        return False
    f.seek(size - 8)
    if f.read(8) != MAGIC:
        contents.problems.append(unfinished)
        return False
    f.seek(size - 8 - _FOOTER_SIZE)
    footer = f.read(_FOOTER_SIZE)
    opcode, length, summary_start, summary_offset_start, summary_crc = struct.unpack(
        "<BQQQI", footer)
    if opcode != 0x02 or length != 20:
        contents.problems.append(unfinished)
        return False
    if summary_start == 0:
        return False  # valid file without summary: scan it
    if not 8 < summary_start <= size - 8 - _FOOTER_SIZE:
        contents.problems.append(f"footer points to a summary at {summary_start}, "
                                 f"outside the file")
        return False
    f.seek(summary_start)
    summary = f.read(size - 8 - _FOOTER_SIZE - summary_start)
    if summary_crc and zlib.crc32(footer[:-4], zlib.crc32(summary)) != summary_crc:
        contents.problems.append("summary CRC mismatch")
        return False
    f.seek(0)
    try:
        parsed = SeekingReader(f).get_summary()
    except Exception as exc:  # mcap raises several types for malformed summaries
        contents.problems.append(f"unreadable summary: {exc}")
        return False
    if parsed is None:
        return False
    contents.schemas.update(parsed.schemas)
    contents.channels.update(parsed.channels)
    if parsed.statistics is not None:
        contents.channel_counts = dict(parsed.statistics.channel_message_counts)
    for ci in parsed.chunk_indexes:
        end = ci.chunk_start_offset + ci.chunk_length
        if end > summary_start:
            contents.problems.append(f"chunk index points past the data section ({end})")
            return False
        comp = ci.compression.encode()
        data_offset = ci.chunk_start_offset + 9 + 28 + 4 + len(comp) + 8
        f.seek(ci.chunk_start_offset + 9 + 24)
        crc, = struct.unpack("<I", f.read(4))
        contents.chunks.append(ChunkRef(
            offset=ci.chunk_start_offset, start_ns=ci.message_start_time,
            end_ns=ci.message_end_time, compression=ci.compression,
            compressed_size=ci.compressed_size, uncompressed_size=ci.uncompressed_size,
            data_offset=data_offset, crc=crc, index_offset=end,
            index_length=ci.message_index_length,
            channels=frozenset(ci.message_index_offsets) if ci.message_index_length else None))
    for mi in parsed.metadata_indexes:  # records in the data section: no CRC of their own
        try:
            if not 8 < mi.offset < summary_start or not 9 <= mi.length <= summary_start - mi.offset:
                raise ValueError(f"its index gives offset {mi.offset}, length {mi.length}")
            f.seek(mi.offset + 9)
            record = Metadata.read(ReadDataStream(BytesIO(f.read(mi.length - 9))))
        except RECORD_ERRORS as exc:
            contents.problems.append(f"metadata record at offset {mi.offset}: unreadable ({exc})")
            continue
        contents.metadata[record.name] = dict(record.metadata)
    if not contents.chunks and sum(contents.channel_counts.values()):
        return False  # messages outside chunks: only a scan finds them
    contents.complete = True
    contents.good_end = summary_start
    return True


def _scan(f: BinaryIO, contents: McapContents, start: int) -> None:
    """Record-by-record scan of the data section (tolerant: stops at the first broken record)."""
    size, pos, last_chunk = contents.file_size, start, None
    counts: dict[int, int] = {}
    while True:
        if pos == size:
            contents.problems.append(f"file ends at offset {pos} without DataEnd/footer "
                                     "(writer stopped before finishing)")
            break
        f.seek(pos)
        head = f.read(9)
        if len(head) < 9:
            contents.problems.append(f"record header cut at offset {pos}")
            break
        opcode, length = RECORD_HEAD.unpack(head)
        if opcode not in _KNOWN_OPCODES and opcode < 0x80:
            contents.problems.append(f"invalid record opcode 0x{opcode:02x} at offset {pos}")
            break
        if pos + 9 + length > size:
            contents.problems.append(f"record at offset {pos} (opcode 0x{opcode:02x}, "
                                     f"{length} bytes) is cut short by the end of the file")
            break
        if opcode in (0x02, 0x0F):  # Footer or DataEnd: the data section is complete
            contents.complete = not contents.problems
            pos += 9 + length
            break
        body = f.read(length) if opcode != 0x06 else f.read(min(length, 64 + 4096))
        try:
            if opcode == 0x03:
                schema = Schema.read(ReadDataStream(BytesIO(body)))
                contents.schemas.setdefault(schema.id, schema)
            elif opcode == 0x04:
                channel = Channel.read(ReadDataStream(BytesIO(body)))
                contents.channels.setdefault(channel.id, channel)
            elif opcode == 0x0C:
                record = Metadata.read(ReadDataStream(BytesIO(body)))
                contents.metadata[record.name] = dict(record.metadata)
            elif opcode == 0x05:
                contents.unchunked_messages += 1
            elif opcode == 0x06:
                last_chunk = _scan_chunk(f, contents, pos, length, body)
            elif opcode == 0x07 and last_chunk is not None and last_chunk.index is not None:
                pass  # the scan built the chunk's index already
        except (BagError, *RECORD_ERRORS) as exc:
            contents.problems.append(str(exc) if isinstance(exc, BagError)
                                     else f"record at offset {pos}: {exc}")
            if opcode in (0x03, 0x04):
                break
        pos += 9 + length
        contents.good_end = pos
    for chunk in contents.chunks:
        for cid, pairs in (chunk.index or {}).items():
            counts[cid] = counts.get(cid, 0) + pairs.shape[0]
    contents.channel_counts = counts


def _scan_chunk(f: BinaryIO, contents: McapContents, pos: int, length: int,
                head: bytes) -> ChunkRef | None:
    start_ns, end_ns, size, crc = CHUNK_HEAD.unpack_from(head, 0)
    comp_len, = struct.unpack_from("<I", head, 28)
    compression = head[32:32 + comp_len].decode()
    compressed_size, = struct.unpack_from("<Q", head, 32 + comp_len)
    data_offset = pos + 9 + 40 + comp_len
    if data_offset + compressed_size > pos + 9 + length:
        raise ValueError("chunk data runs past its record")
    ref = ChunkRef(offset=pos, start_ns=start_ns, end_ns=end_ns, compression=compression,
                   compressed_size=compressed_size, uncompressed_size=size,
                   data_offset=data_offset, crc=crc)
    raw = read_chunk(f, ref, contents.path)
    try:
        ref.index = scan_chunk_records(raw, contents)
    except RECORD_ERRORS as exc:
        raise BagError(f"{contents.path}: chunk at offset {pos}: {exc}") from None
    contents.chunks.append(ref)
    return ref


def open_mcap(f: BinaryIO, path: Path, *, tolerant: bool) -> McapContents:
    """Read what the MCAP file ``path`` (open as ``f``) holds.

    Raises:
        BagError: empty file, not MCAP, not the ros2 profile, or (unless ``tolerant``) not a
            complete file.
    """
    f.seek(0, 2)
    contents = McapContents(path=path, file_size=f.tell())
    if contents.file_size == 0:
        raise BagError(f"{path}: file is empty")
    f.seek(0)
    data_start = _read_header(f, contents)
    if contents.profile != "ros2":
        raise BagError(f"{path}: MCAP profile is {contents.profile!r}, not 'ros2'")
    if not _open_complete(f, contents):
        if contents.problems and not tolerant:
            what = "truncated" if "footer" in contents.problems[0] else "corrupt"
            raise BagError(f"{path}: {what}: {contents.problems[0]}; run 'ifoadrc bag repair' "
                           "on the bag")
        contents.schemas.clear(), contents.channels.clear(), contents.chunks.clear()
        contents.metadata.clear()
        _scan(f, contents, data_start)
        if not contents.complete and not tolerant:
            raise BagError(f"{path}: truncated or damaged ({contents.problems[-1]}); "
                           f"run 'ifoadrc bag repair' on the bag")
    return contents


def verify(f: BinaryIO, contents: McapContents) -> list[str]:
    """Problems found by checking every chunk's CRC, then the data-section CRC (DataEnd)."""
    problems = []
    path = contents.path
    for ref in contents.chunks:
        try:
            read_chunk(f, ref, path)
        except BagError as exc:
            problems.append(str(exc))
    if not problems and contents.complete and contents.good_end >= 8 + 13:
        f.seek(contents.good_end - 13)
        opcode, length, expected = struct.unpack("<BQI", f.read(13))
        if opcode == 0x0F and length == 4 and expected:
            crc, f_pos, end = 0, 0, contents.good_end - 13
            f.seek(0)
            while f_pos < end:
                block = f.read(min(1 << 20, end - f_pos))
                crc, f_pos = zlib.crc32(block, crc), f_pos + len(block)
            if crc != expected:
                problems.append(f"{path}: data section CRC mismatch (corrupt data outside the "
                                "chunks, e.g. a schema or channel record)")
    return problems
