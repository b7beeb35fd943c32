"""Read rosbag2 MCAP bags without ROS: topics, raw messages, decoded messages, typed columns."""
from __future__ import annotations

import heapq
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ._errors import BagError
from ._mcap_reader import ChunkRef, chunk_index, open_mcap, read_chunk, verify
from ._metadata import METADATA_FILE, ROOT_KEY, QosProfile, parse_qos_profiles, read_metadata
from ._msgdefs import typestore_for
from ._series import TopicSeries, assemble, columns

_HEADER_DTYPE = np.dtype([("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("seq", "<u4"),
                          ("log", "<u8"), ("pub", "<u8")])  # packed: 31 bytes per message record


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic.

    Parameters
    ----------
    name, msgtype : str
        Topic name and message type (``pkg/msg/Name``).
    message_count : int
        Messages in the bag.
    channel_ids : tuple of int
        Its MCAP channels (usually one).
    qos : tuple of QosProfile
        Offered QoS profiles of the recorded publishers.
    type_hash : str
        ``RIHS01_...`` type hash, or ``""``.
    definition : str
        The stored ``ros2msg`` schema text.
    """

    name: str
    msgtype: str
    message_count: int
    channel_ids: tuple[int, ...]
    qos: tuple[QosProfile, ...]
    type_hash: str
    definition: str


class RawMessage(NamedTuple):
    """One recorded message as stored.

    Parameters
    ----------
    topic : str
    log_time_ns, publish_time_ns : int
        Receive (log) and publish times, ns since the epoch.
    sequence : int
        MCAP sequence number.
    data : bytes
        The CDR bytes.
    """

    topic: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


class Bag:
    """An open rosbag2 bag (directory with ``metadata.yaml`` + ``.mcap``, or a ``.mcap`` file).

    Parameters
    ----------
    path : Path or str
        The bag directory or its ``.mcap`` file.
    tolerant : bool
        Read a bag whose writer was killed (no footer/summary) or that has damaged chunks:
        every complete, CRC-valid chunk is read, the rest is listed in ``problems``.

    Raises
    ------
    BagError
        Missing, empty, not MCAP, truncated/corrupt (unless tolerant), invalid
        ``metadata.yaml``. Every message is one line naming the file.
    """

    def __init__(self, path: Path | str, *, tolerant: bool = False) -> None:
        self.path = Path(path)
        self.problems: list[str] = []
        self.metadata: dict | None = None
        self.mcap_path = self._resolve()
        try:
            self._file = open(self.mcap_path, "rb")
        except OSError as exc:
            raise BagError(f"{self.mcap_path}: cannot open: {exc.strerror}") from None
        try:
            self.contents = open_mcap(self._file, self.mcap_path, tolerant=tolerant)
            self.problems += self.contents.problems
            self.topics = self._topics()
            self._check_metadata()
        except BaseException:
            self._file.close()
            raise
        self._store = None
        self._layouts: dict[tuple[int, int], list] = {}  # (channel, size) -> CDR layouts

    # -- opening ---------------------------------------------------------------------------------
    def _resolve(self) -> Path:
        p = self.path
        if not p.exists():
            raise BagError(f"{p}: no such file or directory")
        if p.is_file():
            meta = p.parent / METADATA_FILE
            if meta.is_file():
                try:
                    metadata = read_metadata(p.parent)
                except BagError:
                    metadata = None
                if metadata and p.name in metadata[ROOT_KEY]["relative_file_paths"]:
                    self.metadata = metadata
            return p
        if (p / METADATA_FILE).exists():
            self.metadata = read_metadata(p)
            info = self.metadata[ROOT_KEY]
            if info["storage_identifier"] != "mcap":
                raise BagError(f"{p}: storage {info['storage_identifier']!r} is not supported "
                               "(only 'mcap')")
            files = info["relative_file_paths"]
            if len(files) != 1:
                raise BagError(f"{p}: {len(files)} storage files (split bags are not supported)")
            mcap = p / files[0]
            if not mcap.is_file():
                raise BagError(f"{mcap}: listed in metadata.yaml but missing")
            return mcap
        mcaps = sorted(p.glob("*.mcap"))
        if not mcaps:
            raise BagError(f"{p}: not a bag: no metadata.yaml and no .mcap file")
        if len(mcaps) > 1:
            raise BagError(f"{p}: no metadata.yaml and {len(mcaps)} .mcap files")
        self.problems.append(f"{p / METADATA_FILE}: missing")
        return mcaps[0]

    def _topics(self) -> dict[str, TopicInfo]:
        c = self.contents
        by_topic: dict[str, list] = {}
        for channel in c.channels.values():
            schema = c.schemas.get(channel.schema_id)
            if channel.message_encoding != "cdr" or schema is None or \
                    schema.encoding not in ("ros2msg", "ros2idl"):
                raise BagError(f"{self.mcap_path}: channel {channel.topic!r} is not ROS 2 CDR "
                               f"with a ros2msg schema")
            by_topic.setdefault(channel.topic, []).append((channel, schema))
        topics = {}
        for name, entries in by_topic.items():
            channel, schema = entries[0]
            meta = channel.metadata
            qos = parse_qos_profiles(meta.get("offered_qos_profiles", ""), tolerant=True)
            topics[name] = TopicInfo(
                name=name, msgtype=schema.name,
                message_count=sum(c.channel_counts.get(ch.id, 0) for ch, _ in entries),
                channel_ids=tuple(ch.id for ch, _ in entries), qos=qos,
                type_hash=meta.get("topic_type_hash", ""),
                definition=schema.data.decode("utf-8", "replace"))
        return topics

    def _check_metadata(self) -> None:
        if self.metadata is None:
            return
        listed = {e["topic_metadata"]["name"]: e["message_count"]
                  for e in self.metadata[ROOT_KEY]["topics_with_message_count"]}
        actual = {name: t.message_count for name, t in self.topics.items()}
        if listed != actual:
            diff = sorted(k for k in set(listed) | set(actual) if listed.get(k) != actual.get(k))
            self.problems.append(f"{self.path / METADATA_FILE}: message counts differ from the "
                                 f"MCAP file for {', '.join(diff)}")

    # -- summary ---------------------------------------------------------------------------------
    @property
    def complete(self) -> bool:
        """True when the MCAP file was finished (footer and summary) and nothing is damaged."""
        return self.contents.complete and not self.problems

    @property
    def message_count(self) -> int:
        """Messages in the bag (all topics)."""
        return sum(t.message_count for t in self.topics.values())

    @property
    def time_range_ns(self) -> tuple[int, int]:
        """(first, last) log time of the readable chunks, ns; (0, 0) without chunks."""
        chunks = self.contents.chunks
        if not chunks:
            return (0, 0)
        return (min(c.start_ns for c in chunks), max(c.end_ns for c in chunks))

    def verify(self) -> list[str]:
        """Check every CRC (data section and chunks); returns the problems found."""
        return verify(self._file, self.contents)

    def require(self, topics: Iterable[str]) -> None:
        """BagError naming the bag and every topic of ``topics`` that has no message."""
        missing = [t for t in topics if t not in self.topics or self.topics[t].message_count == 0]
        if missing:
            have = ", ".join(sorted(t for t, i in self.topics.items() if i.message_count)) or "none"
            raise BagError(f"{self.path}: no messages on {', '.join(missing)} (topics with "
                           f"messages: {have})")

    @property
    def typestore(self):
        """A rosbags type store built from the bag's own schemas."""
        if self._store is None:
            try:
                self._store = typestore_for({t.msgtype: t.definition for t in self.topics.values()})
            except Exception as exc:  # rosbags raises its own parse errors
                raise BagError(f"{self.mcap_path}: unreadable message definition: {exc}") from None
        return self._store

    # -- messages --------------------------------------------------------------------------------
    def _channel_map(self, topics: Iterable[str] | None) -> dict[int, str]:
        names = list(self.topics) if topics is None else list(topics)
        unknown = [t for t in names if t not in self.topics]
        if unknown:
            raise BagError(f"{self.path}: no topic {', '.join(unknown)} in the bag (has: "
                           f"{', '.join(sorted(self.topics)) or 'none'})")
        return {cid: t for t in names for cid in self.topics[t].channel_ids}

    def _chunk_records(self, ref: ChunkRef, channels: dict[int, str]):
        """(raw chunk, header records sorted by log time, channel) of the wanted channels."""
        raw = read_chunk(self._file, ref, self.mcap_path)
        index = chunk_index(self._file, ref, raw, self.mcap_path)
        offsets = [index[c][:, 1] for c in channels if c in index]
        if not offsets:
            return raw, np.empty(0, dtype=_HEADER_DTYPE), np.empty(0, dtype=np.int64)
        offs = np.concatenate(offsets).astype(np.int64)
        buf = np.frombuffer(raw, dtype=np.uint8)
        if offs.size and (offs.min() < 0 or offs.max() + 31 > buf.size):
            raise BagError(f"{self.mcap_path}: chunk at offset {ref.offset}: message index "
                           "points outside the chunk")
        heads = sliding_window_view(buf, 31)[offs].copy().view(_HEADER_DTYPE).ravel()
        ends = offs + 9 + heads["length"].astype(np.int64)
        if np.any(heads["op"] != 5) or np.any(ends > buf.size) or \
                not np.isin(heads["channel"], list(channels)).all():
            raise BagError(f"{self.mcap_path}: chunk at offset {ref.offset}: message index "
                           "does not match the chunk records")
        order = np.argsort(heads["log"], kind="stable")
        return raw, heads[order], offs[order]

    def _chunks_for(self, channels: dict[int, str]) -> list[ChunkRef]:
        """The chunks that may hold messages of ``channels``, in time order."""
        return sorted((c for c in self.contents.chunks if c.holds(channels)),
                      key=lambda c: (c.start_ns, c.offset))

    def _chunk_messages(self, ref: ChunkRef, channels: dict[int, str]) -> list[RawMessage]:
        raw, heads, offs = self._chunk_records(ref, channels)
        starts = (offs + 31).tolist()
        ends = (offs + 9 + heads["length"].astype(np.int64)).tolist()
        return [RawMessage(channels[cid], log, pub, seq, raw[a:b])
                for log, pub, seq, cid, a, b in zip(heads["log"].tolist(), heads["pub"].tolist(),
                                                    heads["seq"].tolist(),
                                                    heads["channel"].tolist(), starts, ends)]

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        """Raw messages of ``topics`` (default: all) in log-time order (ties: file order).

        Returns
        -------
        Iterator[RawMessage]
        """
        channels = self._channel_map(topics)
        chunks = self._chunks_for(channels)
        if all(a.end_ns <= b.start_ns for a, b in zip(chunks, chunks[1:])):
            for ref in chunks:  # chunks in time order, not overlapping: no merge needed
                yield from self._chunk_messages(ref, channels)
            return

        def stream(k: int, ref: ChunkRef):
            yield (ref.start_ns, k, -1, None)  # sentinel: decompress only when merge gets here
            for i, msg in enumerate(self._chunk_messages(ref, channels)):
                yield (msg.log_time_ns, k, i, msg)

        for _, _, _, msg in heapq.merge(*(stream(k, c) for k, c in enumerate(chunks))):
            if msg is not None:
                yield msg

    def decoded(self, topics: Iterable[str] | None = None) -> Iterator[tuple[RawMessage, object]]:
        """Messages of ``topics`` (default: all) decoded with rosbags, in log-time order.

        Returns
        -------
        Iterator[tuple[RawMessage, object]]
            (raw message, decoded message object) pairs.

        Raises
        ------
        BagError
            A message does not decode.
        """
        store = self.typestore
        for msg in self.messages(topics):
            try:
                yield msg, store.deserialize_cdr(msg.data, self.topics[msg.topic].msgtype)
            except Exception as exc:  # rosbags raises several types on malformed CDR
                raise BagError(f"{self.mcap_path}: message on {msg.topic} at {msg.log_time_ns} "
                               f"ns does not decode: {exc}") from None

    # -- columns ---------------------------------------------------------------------------------
    def read_series(self, topics: Iterable[str], *, skip_damaged: bool = False
                    ) -> dict[str, TopicSeries]:
        """Columns of every message of ``topics``, each chunk decompressed once.

        Parameters
        ----------
        topics : iterable of str
            Topics to read.
        skip_damaged : bool
            Leave out a chunk that does not decompress, fails its CRC or has a bad index (one
            line per chunk appended to ``problems``) instead of raising BagError.

        Returns
        -------
        dict[str, TopicSeries]
            Topic -> its columns.
        """
        topics = list(topics)
        channels = self._channel_map(topics)
        acc = {t: {"log": [], "pub": [], "seq": [], "parts": [], "n": 0} for t in topics}
        for ref in self._chunks_for(channels):
            try:
                raw, heads, offs = self._chunk_records(ref, channels)
            except BagError as exc:
                if not skip_damaged:
                    raise
                self.problems.append(f"{exc} (chunk left out)")
                continue
            if not heads.shape[0]:
                continue
            buf = np.frombuffer(raw, dtype=np.uint8)
            for cid, topic in channels.items():
                sel = heads["channel"] == cid
                if not sel.any():
                    continue
                a, h, o = acc[topic], heads[sel], offs[sel] + 31
                sizes = h["length"].astype(np.int64) - 22
                base = a["n"]
                for size in np.unique(sizes):
                    which = np.nonzero(sizes == size)[0]
                    rows = (sliding_window_view(buf, int(size))[o[which]] if size
                            else np.empty((which.size, 0), dtype=np.uint8))
                    cache = self._layouts.setdefault((cid, int(size)), [])
                    for r, cols in columns(rows, self.topics[topic].msgtype, self.typestore,
                                           cache, str(self.mcap_path)):
                        a["parts"].append((base + which[r], cols))
                a["log"].append(h["log"]), a["pub"].append(h["pub"]), a["seq"].append(h["seq"])
                a["n"] += h.shape[0]
        out = {}
        for topic, a in acc.items():
            n = a["n"]
            cat = (lambda xs, dt: np.concatenate(xs).astype(dt) if xs else np.empty(0, dt))
            log, pub, seq = cat(a["log"], np.int64), cat(a["pub"], np.int64), cat(a["seq"], np.int64)
            fields = assemble(a["parts"], n)
            order = np.argsort(log, kind="stable")
            if n and np.any(order != np.arange(n)):
                log, pub, seq = log[order], pub[order], seq[order]
                fields = {k: v[order] for k, v in fields.items()}
            out[topic] = TopicSeries(topic, self.topics[topic].msgtype, log, pub, seq, fields)
        return out

    def drop_damaged_chunks(self, topics: Iterable[str]) -> list[str]:
        """Leave out, for every later read, each chunk that does not read for ``topics``.

        A chunk is left out when it does not decompress, fails its CRC or has a message index
        that does not match its records.

        Parameters
        ----------
        topics : iterable of str
            Topics whose channels the chunks are checked for.

        Returns
        -------
        list of str
            One line per chunk left out (the BagError message and ``(chunk left out)``).
        """
        channels = self._channel_map(topics)
        good, notes = [], []
        for ref in self.contents.chunks:
            try:
                self._chunk_records(ref, channels)
                good.append(ref)
            except BagError as exc:
                notes.append(f"{exc} (chunk left out)")
        self.contents.chunks[:] = good
        return notes

    def series(self, topic: str, *, skip_damaged: bool = False) -> TopicSeries:
        """Columns of every message of one topic (see :class:`TopicSeries`)."""
        return self.read_series([topic], skip_damaged=skip_damaged)[topic]

    # -- lifetime --------------------------------------------------------------------------------
    def close(self) -> None:
        """Close the MCAP file."""
        self._file.close()

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_bag(path: Path | str, *, tolerant: bool = False) -> Bag:
    """Open a bag for reading.

    Parameters
    ----------
    path : Path or str
        The bag directory or its ``.mcap`` file.
    tolerant : bool
        Also read a bag cut short or with damaged chunks (see :class:`Bag`).

    Returns
    -------
    Bag
    """
    return Bag(path, tolerant=tolerant)
