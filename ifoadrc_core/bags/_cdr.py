"""Vectorized decoding of CDR messages into columns (numpy), for reading millions of messages.

ROS 2 messages are XCDR1 little-endian: a 4-byte encapsulation header (``00 01 00 00``), then
the fields in order, each primitive aligned to its size (at most 8) relative to the end of the
header; a string is a uint32 length (with the terminating NUL) and its bytes; a sequence is a
uint32 count and its elements; a fixed array has no count. So the byte layout of a message is
fixed by its type and by the values of its length prefixes ("guards"). Messages of one topic
with the same size and the same guard values (almost always all of them: same joint names, same
sequence lengths) share one layout, and every field is a strided column of a ``(n, size)`` byte
matrix: one numpy gather per field instead of one Python decode per message.

:func:`layout` walks one message (pure Python, the rosbags type store gives the field types);
:func:`extract` applies a layout to a byte matrix after checking every guard of every row.
Rows whose guards differ get their own layout. Field paths: ``header.stamp.sec``, ``velocity``
(a primitive array/sequence is ONE column of shape ``(n, k)``), ``name`` (string sequence,
``(n, k)`` of str), ``status[0].values[1].key`` (sequences of messages are unrolled).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

_PRIMITIVE = {
    "bool": "?", "byte": "u1", "char": "u1", "uint8": "u1", "int8": "i1", "uint16": "<u2",
    "int16": "<i2", "uint32": "<u4", "int32": "<i4", "uint64": "<u8", "int64": "<i8",
    "float32": "<f4", "float64": "<f8"}
ENCAPSULATION_LE = b"\x00\x01"
_HEADER = 4


class UnsupportedLayout(Exception):
    """The message cannot be walked here (wstring, big-endian, XCDR2): decode it with rosbags."""


@dataclass(frozen=True)
class Leaf:
    """One column: ``kind`` is ``num`` (scalar), ``block`` (k primitives), ``str``, ``strs``."""

    path: str
    kind: str
    dtype: str
    offset: int = 0
    count: int = 1
    spans: tuple[tuple[int, int], ...] = ()  # (offset, length) of each string


@dataclass(frozen=True)
class Layout:
    size: int
    guard_offsets: np.ndarray  # uint32 length prefixes: byte offsets...
    guard_values: np.ndarray   # ...and their values in the sample message
    leaves: tuple[Leaf, ...]


class _Walker:
    def __init__(self, data: bytes, fielddefs) -> None:
        self.data = data
        self.fielddefs = fielddefs
        self.pos = _HEADER
        self.guards: list[tuple[int, int]] = []
        self.leaves: list[Leaf] = []

    def align(self, size: int) -> None:
        rel = self.pos - _HEADER
        self.pos += (-rel) % size

    def u32(self) -> int:
        self.align(4)
        if self.pos + 4 > len(self.data):
            raise UnsupportedLayout("message shorter than its layout")
        value, = struct.unpack_from("<I", self.data, self.pos)
        self.guards.append((self.pos, value))
        self.pos += 4
        return value

    def string(self) -> tuple[int, int]:
        length = self.u32()
        if length == 0 or self.pos + length > len(self.data):
            raise UnsupportedLayout("malformed string")
        span = (self.pos, length - 1)
        self.pos += length
        return span

    def primitive_block(self, path: str, typename: str, count: int, scalar: bool) -> None:
        dtype = _PRIMITIVE[typename]
        size = np.dtype(dtype).itemsize
        if count:
            self.align(size)
        if self.pos + size * count > len(self.data):
            raise UnsupportedLayout("message shorter than its layout")
        kind = "num" if scalar else "block"
        self.leaves.append(Leaf(path, kind, dtype, self.pos, count))
        self.pos += size * count

    def field(self, path: str, desc) -> None:
        nodetype, detail = int(desc[0]), desc[1]
        if nodetype == 1:  # BASE
            typename = detail[0]
            if typename == "string":
                self.leaves.append(Leaf(path, "str", "U", spans=(self.string(),)))
            elif typename in _PRIMITIVE:
                self.primitive_block(path, typename, 1, True)
            else:
                raise UnsupportedLayout(f"field type {typename}")
        elif nodetype == 2:  # NAME: nested message
            self.message(detail, path + ".")
        elif nodetype in (3, 4):  # ARRAY (fixed) / SEQUENCE
            sub, length = detail
            count = length if nodetype == 3 else self.u32()
            subtype, subdetail = int(sub[0]), sub[1]
            if subtype == 1 and subdetail[0] in _PRIMITIVE:
                self.primitive_block(path, subdetail[0], count, False)
            elif subtype == 1 and subdetail[0] == "string":
                spans = tuple(self.string() for _ in range(count))
                self.leaves.append(Leaf(path, "strs", "U", count=count, spans=spans))
            elif subtype == 2:
                for i in range(count):
                    self.message(subdetail, f"{path}[{i}].")
            else:
                raise UnsupportedLayout(f"sequence of {subdetail}")
        else:
            raise UnsupportedLayout(f"node type {nodetype}")

    def message(self, msgtype: str, prefix: str) -> None:
        for name, desc in self.fielddefs[msgtype][1]:
            self.field(prefix + name, desc)


def layout(data: bytes, msgtype: str, fielddefs) -> Layout:
    """The byte layout of the serialized message ``data`` of type ``msgtype``."""
    if data[:2] != ENCAPSULATION_LE:
        raise UnsupportedLayout(f"encapsulation {data[:4].hex()} is not XCDR1 little-endian")
    walker = _Walker(data, fielddefs)
    walker.message(msgtype, "")
    if walker.pos > len(data) or len(data) - walker.pos > 3:  # CDR pads to 4 at most
        raise UnsupportedLayout("message size does not match its layout")
    offsets = np.array([g[0] for g in walker.guards], dtype=np.int64)
    values = np.array([g[1] for g in walker.guards], dtype=np.uint32)
    return Layout(len(data), offsets, values, tuple(walker.leaves))


def guards_match(rows: np.ndarray, lay: Layout) -> np.ndarray:
    """Boolean mask of the rows of the ``(n, size)`` byte matrix that have ``lay``'s guards."""
    if lay.guard_offsets.size == 0:
        return np.ones(rows.shape[0], dtype=bool)
    cols = lay.guard_offsets[:, None] + np.arange(4)
    values = np.ascontiguousarray(rows[:, cols.ravel()]).view("<u4")
    return np.all(values == lay.guard_values, axis=1)


def _strings(rows: np.ndarray, offset: int, length: int) -> np.ndarray:
    if length == 0:
        return np.full(rows.shape[0], "", dtype="U1")
    raw = np.ascontiguousarray(rows[:, offset:offset + length]).view(f"S{length}").ravel()
    if (raw == raw[0]).all():  # the usual case: the same name in every message
        return np.full(raw.shape[0], raw[0].decode("utf-8", "replace"))
    uniq, inverse = np.unique(raw, return_inverse=True)
    decoded = np.array([u.decode("utf-8", "replace") for u in uniq])
    return decoded[inverse.ravel()]


def extract(rows: np.ndarray, lay: Layout) -> dict[str, np.ndarray]:
    """Columns of the ``(n, size)`` byte matrix ``rows`` (all rows must match ``lay``)."""
    out: dict[str, np.ndarray] = {}
    for leaf in lay.leaves:
        if leaf.kind in ("num", "block"):
            size = np.dtype(leaf.dtype).itemsize
            block = np.ascontiguousarray(rows[:, leaf.offset:leaf.offset + size * leaf.count])
            values = block.view(leaf.dtype).reshape(rows.shape[0], leaf.count)
            out[leaf.path] = values[:, 0].copy() if leaf.kind == "num" else values.copy()
        elif leaf.kind == "str":
            out[leaf.path] = _strings(rows, *leaf.spans[0])
        else:
            cols = [_strings(rows, o, n) for o, n in leaf.spans]
            out[leaf.path] = (np.stack(cols, axis=1) if cols
                              else np.empty((rows.shape[0], 0), dtype="U1"))
    return out


def flatten(obj, msgtype: str, fielddefs, prefix: str = "", out: dict | None = None) -> dict:
    """The same paths and values as :func:`extract`, from a decoded (rosbags) message object."""
    out = {} if out is None else out
    for name, desc in fielddefs[msgtype][1]:
        value = getattr(obj, name)
        path = prefix + name
        nodetype, detail = int(desc[0]), desc[1]
        if nodetype == 2:
            flatten(value, detail, fielddefs, path + ".", out)
        elif nodetype in (3, 4) and int(detail[0][0]) == 2:
            for i, item in enumerate(value):
                flatten(item, detail[0][1], fielddefs, f"{path}[{i}].", out)
        elif nodetype in (3, 4):
            out[path] = np.asarray(value) if int(detail[0][0]) == 1 and \
                detail[0][1][0] != "string" else np.array(list(value), dtype=str)
        else:
            out[path] = value
    return out
