"""Repair a bag whose recorder was killed: keep every complete chunk, rebuild index and metadata.

A SIGKILLed recorder leaves an MCAP file without summary and footer (and no ``metadata.yaml``):
its last chunk may be cut short, every earlier chunk is complete because the writer hands each
chunk to the OS in one write. :func:`repair_bag` scans the file tolerantly (CRC-checked chunks),
copies every message of every good chunk to a new file with a full summary, writes
``metadata.yaml`` from the channel records (QoS, type hashes) and from the ``ifoadrc.recording``
metadata record written when recording started, and keeps the original as ``*.mcap.damaged``.
A complete bag with a missing or stale ``metadata.yaml`` only gets a new ``metadata.yaml``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..validation import safe_yaml
from ._errors import BagError
from ._mcap_reader import (RECORD_ERRORS, McapContents, chunk_index, open_mcap, read_chunk, scan_chunk_records,
                           verify)
from ._mcap_writer import McapFileWriter
from ._msgdefs import typestore_for
from ._metadata import (METADATA_FILE, ROOT_KEY, TopicRecord, build_metadata, parse_qos_profiles, read_metadata,
                        write_metadata)
from ._writer import RECORDING_METADATA, finish_bag


@dataclass(frozen=True)
class RepairReport:
    """What :func:`repair_bag` did.

    Parameters
    ----------
    bag : Path
        The bag directory.
    action : str
        ``"none"`` (intact), ``"metadata"`` (metadata.yaml rewritten) or ``"rewritten"`` (MCAP
        file rebuilt).
    topics : dict[str, int]
        Topic -> messages in the repaired bag.
    chunks : int
        Chunks in the repaired bag.
    problems : tuple of str
        The damage found.
    backup : Path or None
        Where the damaged original was kept.
    """

    bag: Path
    action: str
    topics: dict[str, int]
    chunks: int
    problems: tuple[str, ...]
    backup: Path | None

    @property
    def message_count(self) -> int:
        """Messages in the repaired bag."""
        return sum(self.topics.values())

    def summary(self) -> str:
        """One line: the bag, what was done, messages and chunks, the backup."""
        what = {"none": "intact, nothing to repair", "metadata": "metadata.yaml rewritten",
                "rewritten": "MCAP file rebuilt and metadata.yaml written"}[self.action]
        text = f"{self.bag}: {what}; {self.message_count} messages in {self.chunks} chunks"
        if self.backup is not None:
            text += f"; original kept as {self.backup.name}"
        return text


def _locate(path: Path) -> tuple[Path, Path]:
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if path.is_file():
        return path.parent, path
    meta = path / METADATA_FILE
    if meta.is_file():
        try:
            files = read_metadata(path)[ROOT_KEY]["relative_file_paths"]
            if len(files) == 1 and (path / files[0]).is_file():
                return path, path / files[0]
        except BagError:
            pass  # a broken metadata.yaml is what repair rewrites
    mcaps = sorted(path.glob("*.mcap"))
    if not mcaps:
        raise BagError(f"{path}: not a bag: no .mcap file to repair")
    if len(mcaps) > 1:
        raise BagError(f"{path}: {len(mcaps)} .mcap files; pass the one to repair")
    return path, mcaps[0]


def _topics(contents: McapContents, channel_map: dict[int, int]) -> list[tuple]:
    out = []
    for old_id, channel in contents.channels.items():
        if old_id not in channel_map:
            continue
        schema = contents.schemas[channel.schema_id]
        qos = parse_qos_profiles(channel.metadata.get("offered_qos_profiles", ""), tolerant=True)
        out.append((channel.topic, schema.name, channel_map[old_id], qos,
                    channel.metadata.get("topic_type_hash", "")))
    return out


def _custom_data(contents: McapContents) -> tuple[dict[str, str], str]:
    info = dict(contents.metadata.get(RECORDING_METADATA, {}))
    return {k: v for k, v in info.items() if k != "ros_distro"}, info.get("ros_distro", "")


def _metadata_is_current(bag_dir: Path, contents: McapContents) -> bool:
    try:
        info = read_metadata(bag_dir)[ROOT_KEY]
    except BagError:
        return False
    counts = {c.topic: contents.channel_counts.get(cid, 0) for cid, c in contents.channels.items()}
    listed = {e["topic_metadata"]["name"]: e["message_count"]
              for e in info["topics_with_message_count"]}
    return listed == counts and info["relative_file_paths"] == [contents.path.name]


def repair_bag(path: Path | str, *, backup: bool = True) -> RepairReport:
    """Make the bag at ``path`` (directory or ``.mcap``) readable by every rosbag2 reader.

    Parameters
    ----------
    path : Path or str
        Bag directory or its ``.mcap`` file.
    backup : bool
        Keep the damaged original as ``<name>.mcap.damaged`` (else delete it).

    Returns
    -------
    RepairReport

    Raises
    ------
    BagError
        Nothing readable (missing, empty, not MCAP, no header).
    """
    bag_dir, mcap_path = _locate(Path(path))
    with open(mcap_path, "rb") as f:
        contents = open_mcap(f, mcap_path, tolerant=True)
        if contents.complete:  # summary intact: still verify every chunk's data
            good = []
            for ref in contents.chunks:
                try:
                    read_chunk(f, ref, mcap_path)
                    good.append(ref)
                except BagError as exc:
                    contents.problems.append(str(exc))
            contents.chunks = good
            if not contents.problems:  # chunks fine: data-section CRC (schemas, channels...)
                contents.problems += verify(f, contents)
        if contents.complete and not contents.problems:
            counts = {c.topic: contents.channel_counts.get(cid, 0)
                      for cid, c in contents.channels.items()}
            if _metadata_is_current(bag_dir, contents):
                return RepairReport(bag_dir, "none", counts, len(contents.chunks), (), None)
            return _rewrite_metadata(bag_dir, f, contents, counts)
        return _rebuild(bag_dir, mcap_path, f, contents, backup)


def _rewrite_metadata(bag_dir: Path, f, contents: McapContents, counts) -> RepairReport:
    """Complete MCAP, stale metadata.yaml: rebuild the metadata from the file itself."""
    custom, distro = _custom_data(contents)
    rosbag2 = contents.metadata.get("rosbag2", {}).get("serialized_metadata")
    if rosbag2:
        try:
            saved = safe_yaml(rosbag2)
        except yaml.YAMLError:
            saved = None
        if isinstance(saved, dict):  # a damaged copy of the metadata: ignored
            extra = saved.get("custom_data")
            custom = {**custom, **(extra if isinstance(extra, dict) else {})}
            if isinstance(saved.get("ros_distro"), str):
                distro = saved["ros_distro"]
    start = min((c.start_ns for c in contents.chunks), default=0)
    end = max((c.end_ns for c in contents.chunks), default=0)
    topics = []
    for cid, channel in contents.channels.items():
        topics.append(TopicRecord(
            channel.topic, contents.schemas[channel.schema_id].name,
            contents.channel_counts.get(cid, 0),
            parse_qos_profiles(channel.metadata.get("offered_qos_profiles", ""), tolerant=True),
            channel.metadata.get("topic_type_hash", "")))
    write_metadata(bag_dir, build_metadata(relative_file=contents.path.name, topics=topics,
                                           starting_time_ns=start, duration_ns=end - start,
                                           custom_data=custom, ros_distro=distro))
    return RepairReport(bag_dir, "metadata", counts, len(contents.chunks), (), None)


def _message_entries(f, ref, raw: bytes, mcap_path: Path, channel_map, problems: list[str]) -> list[tuple[int, int]]:
    """``(offset, channel id)`` of the chunk's messages of ``channel_map``, in offset order.

    From the chunk's Message Index records when every entry points at a message record inside
    ``raw`` (the chunk itself passed its CRC; its index records have none); otherwise from a walk
    of the chunk's records (a problem is added; a chunk whose records cannot be walked is left out).
    """
    index = chunk_index(f, ref, raw, mcap_path)
    entries = sorted((int(o), cid) for cid, pairs in index.items() if cid in channel_map for o in pairs[:, 1])
    if all(o + 31 <= len(raw) and raw[o] == 0x05 and o + 9 + int.from_bytes(raw[o + 1:o + 9], "little") <= len(raw)
           for o, _ in entries):
        return entries
    try:
        index = scan_chunk_records(raw, McapContents(mcap_path, 0))
    except RECORD_ERRORS as exc:
        problems.append(f"chunk at offset {ref.offset}: message index does not match the chunk and its records "
                        f"cannot be walked ({exc}) (chunk left out)")
        return []
    problems.append(f"chunk at offset {ref.offset}: message index does not match the chunk (rebuilt from its records)")
    return sorted((int(o), cid) for cid, pairs in index.items() if cid in channel_map for o in pairs[:, 1])


def _decoder(contents: McapContents):
    """``decodes(channel id, cdr bytes) -> bool`` with a type store of the bag's own schemas; a
    channel whose schema does not parse keeps its messages undecided (True): ``bag check``
    reports such a schema in one line."""
    channels = {cid: c for cid, c in contents.channels.items() if c.schema_id in contents.schemas}
    try:
        store = typestore_for({contents.schemas[c.schema_id].name: contents.schemas[c.schema_id].data.decode()
                               for c in channels.values()})
    except Exception:  # rosbags' parse errors, undecodable schema text
        return lambda cid, data: True
    names = {cid: contents.schemas[c.schema_id].name for cid, c in channels.items()}

    def decodes(cid: int, data: bytes) -> bool:
        try:
            store.deserialize_cdr(data, names[cid])
            return True
        except Exception:  # rosbags raises several types on malformed CDR
            return False

    return decodes


def _rebuild(bag_dir: Path, mcap_path: Path, f, contents: McapContents,
             backup: bool) -> RepairReport:
    tmp = mcap_path.with_name(mcap_path.name + ".repairing")
    if tmp.exists():
        tmp.unlink()
    try:  # the writer's header may already hit a full disk
        out = McapFileWriter(tmp, compression=(contents.chunks[0].compression or "none")
                             if contents.chunks else "zstd", library="ifoadrc repair")
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    try:
        schema_map = {sid: out.add_schema(s.name, s.encoding, s.data)
                      for sid, s in sorted(contents.schemas.items())}
        channel_map = {cid: out.add_channel(c.topic, c.message_encoding, schema_map[c.schema_id],
                                            c.metadata)
                       for cid, c in sorted(contents.channels.items()) if c.schema_id in schema_map}
        for name, mapping in contents.metadata.items():
            if name != "rosbag2":
                out.add_metadata(name, mapping)
        decodes = _decoder(contents)
        undecodable = 0
        for ref in contents.chunks:
            raw = read_chunk(f, ref, mcap_path)
            entries = _message_entries(f, ref, raw, mcap_path, channel_map, contents.problems)
            for offset, cid in entries:
                length = int(np.frombuffer(raw, "<u8", 1, offset + 1)[0])
                seq, log, pub = np.frombuffer(raw, "<u4", 1, offset + 11)[0], \
                    np.frombuffer(raw, "<u8", 1, offset + 15)[0], \
                    np.frombuffer(raw, "<u8", 1, offset + 23)[0]
                data = raw[offset + 31:offset + 9 + length]
                if not decodes(cid, data):  # damaged inside a chunk without CRC: not copied
                    undecodable += 1
                    continue
                out.write(channel_map[cid], int(log), data, int(pub), int(seq))
            out.flush()
        if undecodable:
            contents.problems.append(f"{undecodable} messages that do not decode left out")
        custom, distro = _custom_data(contents)
        custom["repaired"] = (f"recovered {len(contents.chunks)} complete chunks; "
                              f"{'; '.join(contents.problems) or 'no damage found'}")
        metadata = finish_bag(out, bag_dir, _topics(contents, channel_map), custom, distro,
                              relative_file=mcap_path.name)
        counts = {e["topic_metadata"]["name"]: e["message_count"]
                  for e in metadata[ROOT_KEY]["topics_with_message_count"]}
    except BaseException:
        out.abort()
        tmp.unlink(missing_ok=True)
        raise
    kept = None
    if backup:
        kept = mcap_path.with_name(mcap_path.name + ".damaged")
        os.replace(mcap_path, kept)
    os.replace(tmp, mcap_path)
    return RepairReport(bag_dir, "rewritten", counts, out.chunk_count, tuple(contents.problems),
                        kept)
