"""Lean MCAP writer: chunked, zstd/lz4-compressed, CRC-checked, indexed, crash-tolerant.

Layout written (MCAP spec, ``ros2`` profile): magic, Header; Schema and Channel records in the
data section as soon as a topic is added (outside chunks, so a file cut short still names its
channels); Chunk records, each followed by its Message Index records, written with ONE
unbuffered ``write`` when the chunk is full or :meth:`McapFileWriter.flush` is called (after a
SIGKILL every chunk already handed to the kernel is complete on disk); Metadata records; DataEnd;
the summary (schemas, channels, statistics, chunk indexes, metadata indexes, summary offsets);
Footer with the summary CRC; magic.

Appending a message packs one record header into the open chunk (one ``struct.pack``, two
appends). The other records are written with the ``mcap.records`` classes of the mcap library,
so the record encodings are the library's.
"""
from __future__ import annotations

import struct
import sys
import zlib
from array import array
from pathlib import Path

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex, Schema, Statistics,
    SummaryOffset)

from ._errors import BagError

MAGIC = b"\x89MCAP0\r\n"
COMPRESSIONS = ("zstd", "lz4", "none")
_MESSAGE = struct.Struct("<BQHIQQ")   # opcode, record length, channel, sequence, log, publish
_MESSAGE_HEADER_SIZE = _MESSAGE.size  # 31
RECORD_HEAD = struct.Struct("<BQ")     # opcode, record length
CHUNK_HEAD = struct.Struct("<QQQI")   # start, end, uncompressed size, uncompressed crc
_INDEX_HEAD = struct.Struct("<HI")    # channel id, byte length of (log_time, offset) pairs
assert sys.byteorder == "little", "MCAP is little-endian; this writer packs arrays natively"


def _compressor(compression: str, level: int):
    # Each codec is imported when a file uses it: writing without compression needs neither.
    if compression == "zstd":
        import zstandard

        return "zstd", zstandard.ZstdCompressor(level=level).compress
    if compression == "lz4":
        import lz4.frame

        return "lz4", lambda data: lz4.frame.compress(data, compression_level=max(0, level))
    return "", bytes


class McapFileWriter:
    """Write one ``ros2``-profile MCAP file.

    Parameters
    ----------
    path : Path or str
        The ``.mcap`` file to create (must not exist).
    compression : str
        Chunk compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
    chunk_size_bytes : int
        A chunk is closed once its uncompressed records exceed this size, bytes.
    compression_level : int
        zstd level (1..22) or lz4 level (0..16).
    library : str
        The Header's library string.
    """

    def __init__(self, path: Path | str, *, compression: str = "zstd",
                 chunk_size_bytes: int = 1 << 20, compression_level: int = 3,
                 library: str = "ifoadrc") -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression={compression!r} is not supported: choose {COMPRESSIONS}")
        if not 1024 <= chunk_size_bytes <= 1 << 30:
            raise ValueError(f"chunk_size_bytes={chunk_size_bytes} is out of range: 1024..2**30")
        self.path = Path(path)
        try:
            self._file = open(self.path, "xb", buffering=0)  # unbuffered: every write reaches the OS
        except OSError as exc:
            raise BagError(f"{self.path}: cannot create: {exc.strerror}") from None
        self._compression, self._compress = _compressor(compression, compression_level)
        self._chunk_size = chunk_size_bytes
        self._chunk = bytearray()
        self._index: dict[int, array] = {}
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._channel_counts: dict[int, int] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._start_ns: int | None = None
        self._end_ns = 0
        self._offset = 0
        self._data_crc = 0  # CRC-32 of the data section (magic to DataEnd), for DataEnd
        self.closed = False
        builder = RecordBuilder()
        Header(profile="ros2", library=library).write(builder)
        self._write(MAGIC + builder.end())

    # -- low level -------------------------------------------------------------------------------
    def _write(self, data: bytes | bytearray | memoryview) -> None:
        view = memoryview(data)
        self._data_crc = zlib.crc32(view, self._data_crc)
        while view:
            written = self._file.write(view)
            view = view[written:]
        self._offset += len(data)

    def _write_records(self, *records) -> list[int]:
        offsets = []
        builder = RecordBuilder()
        for record in records:
            offsets.append(self._offset + builder.count)
            record.write(builder)
        self._write(builder.end())
        return offsets

    # -- public API --------------------------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema (written at once); returns its id (1, 2, ...)."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._write_records(schema)
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: dict[str, str]) -> int:
        """Register a channel (written at once); returns its id (1, 2, ...)."""
        if schema_id not in self._schemas:
            raise ValueError(f"schema_id={schema_id} is not a registered schema")
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, metadata=dict(metadata),
                          schema_id=schema_id)
        self._channels[channel.id] = channel
        self._channel_counts[channel.id] = 0
        self._index[channel.id] = array("Q")
        self._write_records(channel)
        return channel.id

    def write(self, channel_id: int, log_time_ns: int, data: bytes | bytearray | memoryview,
              publish_time_ns: int, sequence: int = 0) -> None:
        """Append one message (serialized bytes as they are) to the open chunk."""
        chunk = self._chunk
        index = self._index[channel_id]
        index.append(log_time_ns)
        index.append(len(chunk))
        chunk += _MESSAGE.pack(5, 22 + len(data), channel_id, sequence & 0xFFFFFFFF, log_time_ns,
                               publish_time_ns)
        chunk += data
        if len(chunk) > self._chunk_size:
            self.flush()

    def flush(self) -> bool:
        """Close the open chunk and hand it to the OS; False when it held no message."""
        if not self._chunk:
            return False
        raw = bytes(self._chunk)
        self._chunk = bytearray()
        compressed = self._compress(raw)
        start, end = 2**64 - 1, 0
        index_records = []
        for channel_id, index in self._index.items():
            if not index:
                continue
            pairs = np.frombuffer(index, dtype=np.uint64).reshape(-1, 2)
            if pairs.shape[0] > 1 and np.any(pairs[1:, 0] < pairs[:-1, 0]):
                pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
            start = min(start, int(pairs[0, 0]))  # sorted above
            end = max(end, int(pairs[-1, 0]))
            self._channel_counts[channel_id] += pairs.shape[0]
            body = pairs.tobytes()
            index_records.append((channel_id, _INDEX_HEAD.pack(channel_id, len(body)) + body))
            self._index[channel_id] = array("Q")
        comp_name = self._compression.encode()
        head = (CHUNK_HEAD.pack(start, end, len(raw), zlib.crc32(raw))
                + struct.pack("<I", len(comp_name)) + comp_name + struct.pack("<Q", len(compressed)))
        chunk_record = RECORD_HEAD.pack(Opcode.CHUNK, len(head) + len(compressed)) + head
        chunk_start = self._offset
        chunk_length = len(chunk_record) + len(compressed)
        parts = [chunk_record, compressed]
        offsets: dict[int, int] = {}
        position = chunk_start + chunk_length
        for channel_id, body in index_records:
            offsets[channel_id] = position
            record = RECORD_HEAD.pack(Opcode.MESSAGE_INDEX, len(body)) + body
            parts.append(record)
            position += len(record)
        self._write(b"".join(parts))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_start,
            chunk_length=chunk_length, message_index_offsets=offsets,
            message_index_length=position - chunk_start - chunk_length,
            compression=self._compression, compressed_size=len(compressed),
            uncompressed_size=len(raw)))
        self._start_ns = start if self._start_ns is None else min(self._start_ns, start)
        self._end_ns = max(self._end_ns, end)
        return True

    def add_metadata(self, name: str, metadata: dict[str, str]) -> None:
        """Write a Metadata record (name + string map) into the data section at once."""
        record = Metadata(name=name, metadata={str(k): str(v) for k, v in metadata.items()})
        builder = RecordBuilder()
        record.write(builder)
        offset = self._offset
        data = builder.end()
        self._write(data)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(data), name=name))

    @property
    def message_count(self) -> int:
        """Messages written so far (closed chunks and the open one)."""
        return sum(self.channel_message_counts.values())

    @property
    def channel_message_counts(self) -> dict[int, int]:
        return {cid: n + len(self._index[cid]) // 2 for cid, n in self._channel_counts.items()}

    @property
    def time_range_ns(self) -> tuple[int, int]:
        """(first, last) log time of the closed chunks; (0, 0) before the first chunk."""
        return (self._start_ns or 0, self._end_ns) if self._start_ns is not None else (0, 0)

    @property
    def chunk_count(self) -> int:
        return len(self._chunk_indexes)

    @property
    def bytes_written(self) -> int:
        return self._offset

    def close(self) -> None:
        """Flush the open chunk, then write DataEnd, the summary, Footer and magic."""
        if self.closed:
            return
        self.flush()
        self._write_records(DataEnd(data_section_crc=self._data_crc))  # CRC of all before it
        summary_start = self._offset
        builder = RecordBuilder()
        groups: list[SummaryOffset] = []

        def group(opcode: int, records) -> None:
            first = builder.count
            for record in records:
                record.write(builder)
            if builder.count > first:
                groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + first,
                                            group_length=builder.count - first))

        counts = self.channel_message_counts
        start, end = self.time_range_ns
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [Statistics(
            message_count=sum(counts.values()), schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0,
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=start, message_end_time=end, channel_message_counts=counts)])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in groups:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start,
                                     summary_offset_start), crc)
        footer = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
               summary_crc=crc).write(footer)
        self._write(summary + footer.end() + MAGIC)
        self._file.close()
        self.closed = True

    def abort(self) -> None:
        """Close the file as it is (no summary): what a crash leaves, for tests and repair."""
        if not self.closed:
            self._file.close()
            self.closed = True
