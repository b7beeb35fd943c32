"""Running a sweep: chunks of scenarios, locally or on a Dask cluster, kept in ``DIR/chunks``.

Chunk ``c`` holds scenarios ``c * chunk_size ...`` (:func:`chunk_points`) whatever runs it, and
every scenario depends only on its index, so a local run, a resumed run and a cluster run write
the same rows. Each finished chunk is written atomically (``chunk_NNNNNN.parquet``, written to a
temporary name, then renamed) next to ``sweep.json`` (the spec's fingerprint); a run started
again with the same spec skips the chunks already there. A different spec in the same DIR is
refused unless ``restart`` clears the chunks.

Backends: ``scheduler=None`` runs the chunks in this process (``processes=1``) or in a pool of
``processes`` worker processes; ``scheduler="tcp://host:port"`` submits them to an existing
Dask ``distributed`` scheduler (the workers need the same ``ifoadrc`` installed).
"""
from __future__ import annotations

import json
import os
import shutil
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path
from typing import Any, Callable, Iterator, TextIO

from ._evaluate import RESULT_COLUMNS, chunk_points, evaluate_chunk, n_chunks
from ._spec import SweepSpec

__all__ = ["SweepRunError", "run_sweep", "SweepRun", "read_results", "results_schema", "Progress", "chunk_task",
           "arrow"]

class SweepRunError(ValueError):
    """A sweep that cannot run or be read: one line (missing extra, foreign DIR, missing chunks,
    unreachable scheduler)."""


CHUNK_DIR = "chunks"
MANIFEST = "sweep.json"
_BOOL = {"eig_stable", "finite", "tail_saturated", "diverged", "well_behaved", "meets_requirement"}


def arrow():
    """``(pyarrow, pyarrow.parquet)``; a one-line ``SweepRunError`` when the sweep extra is missing."""
    try:
        import pyarrow as pa  # the sweep extra (results files): optional
        import pyarrow.parquet as pq
    except ImportError:
        raise SweepRunError("ifoadrc sweep needs pyarrow (the sweep extra): pip install '.[sweep]'") from None
    return pa, pq


def results_schema(spec: SweepSpec):
    """The columns of the results file (a ``pyarrow.Schema``): index, point, seed, algorithm, the
    axes, then :data:`RESULT_COLUMNS`."""
    pa, _ = arrow()
    fields = [pa.field("index", pa.int64()), pa.field("point", pa.int64()), pa.field("seed", pa.int64()),
              pa.field("algorithm", pa.string())]
    fields += [pa.field(a.name, pa.string() if a.categorical else pa.float64()) for a in spec.axes]
    fields += [pa.field(c, pa.bool_() if c in _BOOL else pa.float64()) for c in RESULT_COLUMNS]
    return pa.schema(fields)


def chunk_task(spec: SweepSpec, chunk: int) -> tuple[int, list[dict[str, Any]], float]:
    """Evaluate one chunk (what a worker runs): ``(chunk, rows, seconds)``."""
    t0 = time.perf_counter()
    rows = evaluate_chunk(spec, chunk_points(spec, chunk))
    return chunk, rows, time.perf_counter() - t0


class Progress:
    """Runs done, rate and ETA on one line of ``stream`` (rewritten in place on a terminal,
    else at most every ``every_s`` seconds and at the end)."""

    def __init__(self, total: int, done: int = 0, stream: TextIO | None = None, every_s: float = 5.0,
                 enabled: bool = True) -> None:
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every_s, self.enabled = every_s, enabled
        self.t0 = time.perf_counter()
        self._last = -1e9

    def line(self) -> str:
        """The progress text."""
        dt = time.perf_counter() - self.t0
        rate = (self.done - self.start_done) / dt if dt > 0 else 0.0
        left = self.total - self.done
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        pct = 100.0 * self.done / self.total if self.total else 100.0
        return f"sweep: {self.done}/{self.total} runs ({pct:.0f} %), {rate:.1f} runs/s, ETA {eta}"

    def update(self, n: int) -> None:
        """``n`` more runs are done."""
        self.done += n
        if not self.enabled:
            return
        now = time.perf_counter()
        final = self.done >= self.total
        if self.tty:
            self.stream.write("\r" + self.line() + ("\n" if final else ""))
            self.stream.flush()
        elif final or now - self._last >= self.every_s:
            self._last = now
            print(self.line(), file=self.stream, flush=True)


@dataclass(frozen=True)
class SweepRun:
    """What :func:`run_sweep` did: chunks run now / already there, wall time, backend."""

    chunks_run: int
    chunks_reused: int
    scenarios: int
    wall_s: float
    compute_s: float
    backend: str


def _chunk_path(out: Path, c: int) -> Path:
    return out / CHUNK_DIR / f"chunk_{c:06d}.parquet"


def _write_chunk(spec: SweepSpec, out: Path, c: int, rows: list[dict[str, Any]]) -> None:
    pa, pq = arrow()
    path = _chunk_path(out, c)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    pq.write_table(pa.Table.from_pylist(rows, schema=results_schema(spec)), tmp)
    os.replace(tmp, path)


def _prepare(spec: SweepSpec, out: Path, restart: bool) -> list[int]:
    """The chunks still to run (the manifest checked or written)."""
    cdir = out / CHUNK_DIR
    man = out / MANIFEST
    fp = spec.fingerprint()
    if restart and cdir.exists():
        shutil.rmtree(cdir)
    if man.exists() and cdir.exists():
        try:
            old = json.loads(man.read_text()).get("fingerprint")
        except (OSError, ValueError):
            old = None
        if old != fp:
            raise SweepRunError(f"--out={str(out)!r} is not allowed: it holds chunks of another sweep (fingerprint "
                             f"{old}, this one {fp}); use another directory or --restart")
    cdir.mkdir(parents=True, exist_ok=True)
    man.write_text(json.dumps({"fingerprint": fp, "scenarios": spec.scenarios, "chunks": n_chunks(spec),
                               "chunk_size": spec.chunk_size, "spec": spec.as_dict()}, indent=1))
    for stale in cdir.glob("*.tmp*"):
        stale.unlink()
    return [c for c in range(n_chunks(spec)) if not _chunk_path(out, c).exists()]


def _local(spec: SweepSpec, todo: list[int], processes: int) -> Iterator[tuple[int, list[dict[str, Any]], float]]:
    if processes == 1 or len(todo) < 2:
        for c in todo:
            yield chunk_task(spec, c)
        return
    # not "fork": the parent holds threads (pyarrow's pool, BLAS) whose locks a forked child may
    # inherit held (workers hung); the fork server is a clean process that forks the workers
    if "forkserver" in get_all_start_methods():
        ctx = get_context("forkserver")
        ctx.set_forkserver_preload(["ifoadrc_core.sweeps"])
    else:
        ctx = get_context("spawn")
    with ProcessPoolExecutor(min(processes, len(todo)), mp_context=ctx) as pool:
        pending = set()
        queue = list(todo)
        while queue or pending:
            while queue and len(pending) < 2 * processes:  # a short queue: finished chunks are kept promptly
                pending.add(pool.submit(chunk_task, spec, queue.pop(0)))
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()


def _dask(spec: SweepSpec, todo: list[int], address: str,
          timeout_s: float) -> Iterator[tuple[int, list[dict[str, Any]], float]]:
    try:
        from distributed import Client, as_completed  # the sweep extra: imported only for --scheduler
    except ImportError:
        raise SweepRunError("--scheduler needs dask and distributed (the sweep extra): "
                            "pip install '.[sweep]'") from None

    try:
        client = Client(address, timeout=f"{timeout_s}s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise SweepRunError(f"--scheduler={address!r} is not allowed: cannot reach the Dask scheduler "
                         f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    try:
        fp = spec.fingerprint()
        spec_f = client.scatter(spec, broadcast=True)
        futs = [client.submit(chunk_task, spec_f, c, key=f"ifoadrc-sweep-{fp}-{c}", pure=False) for c in todo]
        for f in as_completed(futs, loop=client.loop):
            yield f.result()
    finally:
        client.close()


def run_sweep(spec: SweepSpec, out: Path | str, *, processes: int = 2, scheduler: str | None = None,
              restart: bool = False, progress: bool = True, on_chunk: Callable[[int], None] | None = None,
              scheduler_timeout_s: float = 20.0) -> SweepRun:
    """Run every chunk not yet in ``out/chunks`` (see the module docstring).

    Parameters
    ----------
    spec : SweepSpec
    out : Path or str
        Output directory (created).
    processes : int
        Local worker processes (>= 1; ignored with ``scheduler``).
    scheduler : str, optional
        Address of a Dask distributed scheduler.
    restart : bool
        Remove the chunks already there first.
    progress : bool
        Print the progress line on stderr.
    on_chunk : callable, optional
        Called with the chunk number after each chunk is written.
    scheduler_timeout_s : float
        How long to try to reach the scheduler (s).

    Returns
    -------
    SweepRun
    """
    if isinstance(processes, bool) or not isinstance(processes, int) or processes < 1:
        raise ValueError(f"processes={processes!r} is out of range: it must be an integer >= 1")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    todo = _prepare(spec, out, restart)
    total = n_chunks(spec)
    sizes = {c: len(range(c * spec.chunk_size, min((c + 1) * spec.chunk_size, spec.scenarios))) for c in range(total)}
    bar = Progress(spec.scenarios, spec.scenarios - sum(sizes[c] for c in todo), enabled=progress)
    it = _dask(spec, todo, scheduler, scheduler_timeout_s) if scheduler else _local(spec, todo, processes)
    compute = 0.0
    for c, rows, dt in it:
        _write_chunk(spec, out, c, rows)
        compute += dt
        bar.update(len(rows))
        if on_chunk is not None:
            on_chunk(c)
    backend = f"dask {scheduler}" if scheduler else f"local, {processes} process{'es' if processes > 1 else ''}"
    return SweepRun(len(todo), total - len(todo), spec.scenarios, time.perf_counter() - t0, compute, backend)


def read_results(spec: SweepSpec, out: Path | str):
    """Every chunk of ``out/chunks`` as one ``pyarrow.Table`` sorted by scenario index.

    Raises
    ------
    SweepRunError
        If a chunk is missing (the sweep has not finished).
    """
    out = Path(out)
    missing = [c for c in range(n_chunks(spec)) if not _chunk_path(out, c).exists()]
    if missing:
        raise SweepRunError(f"--out={str(out)!r} is not allowed: {len(missing)} of {n_chunks(spec)} chunks are "
                         f"missing (first: {missing[0]}): run the sweep to the end")
    pa, pq = arrow()
    schema = results_schema(spec)
    tables = [pq.read_table(_chunk_path(out, c), schema=schema) for c in range(n_chunks(spec))]
    return pa.concat_tables(tables).sort_by("index")
