"""rosbag2 bag directory writer: ``<dir>/metadata.yaml`` + ``<dir>/<name>_0.mcap``."""
from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import yaml

from ._errors import BagError
from ._mcap_writer import McapFileWriter
from ._metadata import (
    ROOT_KEY, QosProfile, TopicRecord, build_metadata, dump_qos_profiles, write_metadata)
from ._msgdefs import MessageDefinition, message_definition, normalize_msgtype

#: MCAP metadata record written at start, so a bag cut short still tells how it was recorded.
RECORDING_METADATA = "ifoadrc.recording"


class _Topic(NamedTuple):
    """A written topic: the row :func:`bag_metadata_of` and :func:`finish_bag` take."""

    name: str
    msgtype: str
    channel_id: int
    qos: tuple[QosProfile, ...]
    type_hash: str


class BagWriter:
    """Write a rosbag2 bag (MCAP storage, ``metadata.yaml`` version 9) from serialized messages.

    Messages are written as given (CDR bytes as received); nothing is decoded or re-encoded.

    Parameters
    ----------
    path : Path or str
        Bag directory to create (must not exist; its parent is created).
    compression : str
        MCAP chunk compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
    chunk_size_bytes : int
        Uncompressed chunk size that closes a chunk, bytes.
    compression_level : int
        zstd 1..22, lz4 0..16.
    ros_distro : str
        Written to ``metadata.yaml`` (``ros_distro``).
    recording_info : dict[str, str] or None
        String map stored at once as the MCAP metadata record ``ifoadrc.recording`` (and
        restored by repair into ``custom_data``).

    Raises
    ------
    BagError
        The directory exists or cannot be created.
    """

    def __init__(self, path: Path | str, *, compression: str = "zstd",
                 chunk_size_bytes: int = 1 << 20, compression_level: int = 3,
                 ros_distro: str = "", recording_info: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path}: already exists; choose a new bag directory")
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f"{self.path}: cannot create directory: {exc.strerror}") from None
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self.ros_distro = ros_distro
        self.custom_data: dict[str, str] = {}
        self._mcap = McapFileWriter(self.mcap_path, compression=compression,
                                    chunk_size_bytes=chunk_size_bytes,
                                    compression_level=compression_level, library="ifoadrc")
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        info = dict(recording_info or {})
        info.setdefault("ros_distro", ros_distro)
        self._mcap.add_metadata(RECORDING_METADATA, info)

    def add_topic(self, name: str, msgtype: str, *, qos: tuple[QosProfile, ...] = (),
                  definition: MessageDefinition | None = None) -> int:
        """Register a topic.

        Parameters
        ----------
        name : str
            Topic name.
        msgtype : str
            ``pkg/msg/Name`` or ``pkg/Name``.
        qos : tuple of QosProfile
            Offered QoS profiles of the publishers.
        definition : MessageDefinition or None
            The schema; default :func:`message_definition` of ``msgtype``.

        Returns
        -------
        int
            The channel id to pass to :meth:`write`.
        """
        msgtype = normalize_msgtype(msgtype)
        if name in self._topics:
            raise ValueError(f"topic {name!r} is already in the bag")
        definition = definition or message_definition(msgtype)
        if msgtype not in self._schemas:
            self._schemas[msgtype] = self._mcap.add_schema(msgtype, definition.encoding,
                                                           definition.text.encode())
        channel_id = self._mcap.add_channel(name, "cdr", self._schemas[msgtype], {
            "offered_qos_profiles": dump_qos_profiles(qos),
            "topic_type_hash": definition.type_hash})
        self._topics[name] = _Topic(name, msgtype, channel_id, tuple(qos), definition.type_hash)
        return channel_id

    @property
    def topics(self) -> dict[str, int]:
        """Topic name -> channel id."""
        return {t.name: t.channel_id for t in self._topics.values()}

    def write(self, channel_id: int, log_time_ns: int, data: bytes | bytearray | memoryview,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one serialized message.

        Parameters
        ----------
        channel_id : int
            From :meth:`add_topic`.
        log_time_ns : int
            Receive time, ns since the epoch.
        data : bytes-like
            The CDR bytes, stored as they are.
        publish_time_ns : int or None
            Publish time, ns; default ``log_time_ns``.
        sequence : int
            MCAP sequence number.
        """
        self._mcap.write(channel_id, log_time_ns, data,
                         log_time_ns if publish_time_ns is None else publish_time_ns, sequence)

    def flush(self) -> bool:
        """Close the open chunk and hand it to the OS (bounded loss after a crash)."""
        return self._mcap.flush()

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._mcap.message_count

    @property
    def bytes_written(self) -> int:
        """Bytes handed to the OS so far."""
        return self._mcap.bytes_written

    def topic_counts(self) -> dict[str, int]:
        """Topic name -> messages written so far."""
        counts = self._mcap.channel_message_counts
        return {t.name: counts[t.channel_id] for t in self._topics.values()}

    def metadata(self) -> dict:
        """The ``metadata.yaml`` mapping for the messages written so far (closed chunks)."""
        return bag_metadata_of(self._mcap, list(self._topics.values()), self.custom_data, self.ros_distro)

    def close(self) -> Path:
        """Finish the MCAP file (summary, footer) and write ``metadata.yaml``; returns the dir."""
        if not self._mcap.closed:
            finish_bag(self._mcap, self.path, list(self._topics.values()), self.custom_data, self.ros_distro)
        return self.path

    def abort(self) -> None:
        """Stop without summary or ``metadata.yaml`` (what a SIGKILL leaves; for tests)."""
        self._mcap.abort()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def bag_metadata_of(mcap: McapFileWriter, topics: list[tuple], custom_data: dict[str, str],
                    ros_distro: str, relative_file: str | None = None) -> dict:
    """``metadata.yaml`` of the messages ``mcap`` holds; topics: (name, type, channel, qos, hash).

    ``relative_file`` defaults to the MCAP file's own name."""
    counts = mcap.channel_message_counts
    start, end = mcap.time_range_ns
    return build_metadata(
        relative_file=relative_file or mcap.path.name,
        topics=[TopicRecord(name, msgtype, counts[cid], tuple(qos), type_hash)
                for name, msgtype, cid, qos, type_hash in topics],
        starting_time_ns=start, duration_ns=end - start, custom_data=custom_data,
        ros_distro=ros_distro)


def finish_bag(mcap: McapFileWriter, bag_dir: Path, topics: list[tuple],
               custom_data: dict[str, str], ros_distro: str,
               relative_file: str | None = None) -> dict:
    """Close ``mcap`` the way rosbag2 does and write ``bag_dir/metadata.yaml``."""
    mcap.flush()
    metadata = bag_metadata_of(mcap, topics, custom_data, ros_distro, relative_file)
    # rosbag2's MCAP plugin stores the same metadata in a "rosbag2" metadata record.
    mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
        metadata[ROOT_KEY], sort_keys=False)})
    mcap.close()
    write_metadata(bag_dir, metadata)
    return metadata


__all__ = ["BagWriter", "RECORDING_METADATA", "bag_metadata_of", "finish_bag"]
