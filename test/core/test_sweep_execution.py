"""Execution of ``ifoadrc sweep``: a sweep killed with SIGKILL resumes to the same results, and a
real Dask ``distributed.LocalCluster`` (two worker processes over TCP on localhost) gives the
same results as the local run."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ifoadrc_core.sweeps import load_sweep, n_chunks, read_results, run_sweep

SPEC = """\
name: execution
preset: section5
algorithms: [io, fo, ifo]
discretization: accurate
seed: 11
samples: {samples}
chunk_size: {chunk}
run: {{duration_s: 0.05, step: 1.0}}
axes:
  gain_scale: {{range: [0.5, 3.0], log: true}}
  b_ratio: {{range: [0.5, 2.0]}}
  discretization: {{values: [paper, accurate]}}
"""


def _spec(tmp: Path, samples: int, chunk: int) -> Path:
    p = tmp / "sweep.yaml"
    p.write_text(SPEC.format(samples=samples, chunk=chunk))
    return p


def _assert_same(a, b) -> None:
    """Equal tables: the same deterministic computation of the same chunks (same code path)."""
    assert a.column_names == b.column_names and a.num_rows == b.num_rows
    for name in a.column_names:
        assert a.column(name).to_pylist() == b.column(name).to_pylist(), name


def test_sweep_killed_with_sigkill_resumes_to_the_uninterrupted_results(tmp_path):
    path = _spec(tmp_path, 10, 3)
    spec = load_sweep(path)
    total = n_chunks(spec)
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-c",
           "import sys; from ifoadrc_core.studies.sweep import main; sys.exit(main(sys.argv[1:]))",
           str(path), "--out", str(killed), "--processes", "1", "--quiet", "--no-maps"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    chunks = killed / "chunks"
    deadline = time.monotonic() + 25.0
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list(chunks.glob("chunk_*.parquet"))) >= 3:
                break
            time.sleep(0.02)
        assert proc.poll() is None, f"the sweep ended before it was killed: {proc.stderr.read().decode()}"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    kept = len(list(chunks.glob("chunk_*.parquet")))
    assert 3 <= kept < total
    # the same command again: continues with the chunks that are there
    run = run_sweep(spec, killed, processes=1, progress=False)
    assert run.chunks_reused == kept and run.chunks_run == total - kept
    assert not list(chunks.glob("*.tmp*"))
    whole = tmp_path / "whole"
    run_sweep(spec, whole, processes=1, progress=False)
    _assert_same(read_results(spec, killed), read_results(spec, whole))


def test_local_cluster_over_tcp_gives_the_local_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = load_sweep(_spec(tmp_path, 8, 4))
    local = tmp_path / "local"
    run_sweep(spec, local, processes=1, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None, silence_logs=40) as cluster:
        addr = cluster.scheduler_address
        assert addr.startswith("tcp://127.0.0.1:")
        run = run_sweep(spec, tmp_path / "dask", scheduler=addr, progress=False)
        with distributed.Client(addr) as client:
            workers = client.scheduler_info()["workers"]
    assert run.chunks_run == n_chunks(spec) and run.backend == f"dask {addr}"
    assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)
    _assert_same(read_results(spec, tmp_path / "dask"), read_results(spec, local))


def test_unreachable_scheduler_is_one_line(tmp_path):
    pytest.importorskip("distributed")
    from ifoadrc_core.sweeps import SweepRunError

    spec = load_sweep(_spec(tmp_path, 2, 3))
    with pytest.raises(SweepRunError) as ei:
        run_sweep(spec, tmp_path / "o", scheduler="tcp://127.0.0.1:9", progress=False, scheduler_timeout_s=1.0)
    msg = str(ei.value)
    assert msg.startswith("--scheduler='tcp://127.0.0.1:9' is not allowed: cannot reach the Dask scheduler")
    assert "\n" not in msg
