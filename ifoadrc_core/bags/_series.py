"""Typed columns of a topic (:class:`TopicSeries`) built from message byte matrices."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _cdr
from ._errors import BagError


@dataclass
class TopicSeries:
    """All messages of one topic as columns, in log-time order.

    ``fields`` maps a field path (``header.stamp.sec``, ``velocity``, ``name``, ``data``) to an
    array with one row per message; a primitive sequence of constant length k is ``(n, k)``; a
    field whose shape changes between messages is an object array.

    Parameters
    ----------
    topic, msgtype : str
        Topic name and message type.
    log_time_ns, publish_time_ns, sequence : numpy.ndarray
        Receive (log) time, publish time (int64 ns) and sequence number of each message.
    fields : dict[str, numpy.ndarray]
        Field path -> column.
    """

    topic: str
    msgtype: str
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    sequence: np.ndarray
    fields: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.log_time_ns.shape[0])

    def __getitem__(self, path: str) -> np.ndarray:
        try:
            return self.fields[path]
        except KeyError:
            raise KeyError(f"{self.topic} ({self.msgtype}) has no field {path!r}; fields: "
                           f"{', '.join(sorted(self.fields)) or 'none (no messages)'}") from None

    def stamp_ns(self, prefix: str = "header.stamp") -> np.ndarray:
        """``sec * 1e9 + nanosec`` of a ``builtin_interfaces/Time`` field.

        Parameters
        ----------
        prefix : str
            Path of the Time field.

        Returns
        -------
        numpy.ndarray
            int64 ns per message.
        """
        return (self[f"{prefix}.sec"].astype(np.int64) * 1_000_000_000
                + self[f"{prefix}.nanosec"].astype(np.int64))

    def named(self, path: str, name: str, names: str = "name") -> np.ndarray:
        """Column ``path`` at the entry called ``name`` in the per-message list ``names``.

        JointState style: ``series.named("velocity", "rotor")``.

        Parameters
        ----------
        path : str
            An array field (``position``, ``velocity``).
        name : str
            The entry.
        names : str
            The field listing the entry names.

        Returns
        -------
        numpy.ndarray
            One value per message.

        Raises
        ------
        KeyError
            ``name`` is not one constant entry of ``names``.
        """
        labels = self[names]
        hits = np.nonzero(labels[0] == name)[0] if len(self) else np.array([], dtype=int)
        if len(self) == 0 or hits.size != 1 or np.any(labels != labels[0]):
            raise KeyError(f"{self.topic}: {name!r} is not one constant entry of {names!r}")
        return self[path][:, int(hits[0])]


def assemble(parts: list[tuple[np.ndarray, dict]], n: int) -> dict[str, np.ndarray]:
    """Join column parts (row positions, columns) into full columns of n rows."""
    paths: dict[str, None] = {}
    for _, cols in parts:
        paths.update(dict.fromkeys(cols))
    out: dict[str, np.ndarray] = {}
    for path in paths:
        pieces = [(rows, cols[path]) for rows, cols in parts if path in cols]
        covered = sum(r.shape[0] for r, _ in pieces)
        shapes = {c.shape[1:] for _, c in pieces}
        kinds = {c.dtype.kind for _, c in pieces}
        if covered == n and len(shapes) == 1 and len(kinds) == 1 and "O" not in kinds:
            rows = np.concatenate([r for r, _ in pieces])
            values = np.concatenate([c for _, c in pieces])
            if np.all(rows[1:] > rows[:-1]):  # parts in row order (one layout): no scatter
                column = values
            else:
                column = np.empty_like(values)
                column[rows] = values
        else:
            column = np.empty(n, dtype=object)
            for rows, values in pieces:
                for r, v in zip(rows, values):
                    column[r] = v
        out[path] = column
    return out


def columns(rows: np.ndarray, msgtype: str, store, cache: list, where: str
            ) -> list[tuple[np.ndarray, dict]]:
    """Column parts of the byte matrix ``rows`` (messages of one size): the layouts in ``cache``
    (grown as new guard patterns appear) first, rosbags for rows no layout covers."""
    fielddefs = store.fielddefs
    parts, todo = [], np.arange(rows.shape[0])
    for lay in cache:
        if not todo.size:
            break
        mask = _cdr.guards_match(rows[todo], lay)
        if mask.any():
            parts.append((todo[mask], _cdr.extract(rows[todo[mask]], lay)))
            todo = todo[~mask]
    while todo.size:
        sample = rows[todo[0]].tobytes()
        try:
            lay = _cdr.layout(sample, msgtype, fielddefs)
        except (_cdr.UnsupportedLayout, KeyError):
            break
        if len(cache) < 16:
            cache.append(lay)
        mask = _cdr.guards_match(rows[todo], lay)
        parts.append((todo[mask], _cdr.extract(rows[todo[mask]], lay)))
        todo = todo[~mask]
    for r in todo:  # rows no layout covers: decode with rosbags, one by one
        try:
            obj = store.deserialize_cdr(rows[r].tobytes(), msgtype)
        except Exception as exc:  # rosbags raises several types on malformed CDR
            raise BagError(f"{where}: a {msgtype} message does not decode: {exc}") from None
        cols = {}
        for k, v in _cdr.flatten(obj, msgtype, fielddefs).items():
            col = np.empty(1, dtype=object)
            col[0] = v
            cols[k] = np.asarray([v]) if np.ndim(v) == 0 else col
        parts.append((np.array([r]), cols))
    return parts
