"""Fuzzing bag bytes (hypothesis; settings in fuzz_helpers): a recorded bag is damaged (cut,
bytes overwritten, zeroed, deleted or inserted anywhere in the MCAP file; metadata.yaml cut or
edited) and given to ``ifoadrc bag check|info|repair`` and ``ifoadrc score``.

Properties: no traceback, every line on stderr is one message of the command (``ifoadrc bag
VERB: ...`` / ``ifoadrc score: ...``), the exit code is 0 or 1; a repair that succeeds leaves a bag
``bag check`` passes, with no more messages than the intact one, and no ``.repairing`` or
``.tmp`` file behind; ``score`` scores the step response up to the damage (no more samples than
from the intact bag; each problem one ``ifoadrc score:`` line) or refuses the bag in one line.
"""
from __future__ import annotations

import functools
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies as st

from bag_messages import write_bag
from cli_helpers import run_cli
from fuzz_helpers import fuzz
from scoring_helpers import CONTROLLER, second_order_step, write_stack_bag

TS = 1.0 / 16000.0


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> Path:
    return write_bag(tmp_path_factory.mktemp("plain") / "run", n=600)


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Path:
    t = np.arange(1600) * TS
    speed = 1000.0 * np.where(t >= 0.01, second_order_step(t - 0.01, 0.5, 90.0), 0.0)
    ctrl = dict(CONTROLLER, **{"reference.times_s": [0.01], "reference.values_rpm": [1000.0]})
    return write_stack_bag(tmp_path_factory.mktemp("stack") / "run", speed, controller=ctrl, chunk_size_bytes=4096)


def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


@st.composite
def damage(draw, size: int):
    """A list of edits of a file of ``size`` bytes (applied in order, clipped to the file)."""
    ops = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["cut", "overwrite", "zero", "delete", "insert"]))
        at = draw(st.integers(0, size - 1) | st.integers(max(0, size - 64), size - 1) | st.integers(0, 64))
        ops.append((kind, at, draw(st.binary(min_size=1, max_size=16)), draw(st.integers(1, 600))))
    return ops


def _apply(data: bytes, ops) -> bytes:
    b = bytearray(data)
    for kind, at, raw, n in ops:
        at = min(at, len(b))
        if kind == "cut":
            del b[at:]
        elif kind == "overwrite":
            b[at:at + len(raw)] = raw
        elif kind == "zero":
            b[at:at + n] = bytes(len(b[at:at + n]))
        elif kind == "delete":
            del b[at:at + n]
        else:
            b[at:at] = raw
    return bytes(b)


def _damaged_copy(src: Path, dest: Path, ops, meta_cut: int | None) -> Path:
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(src, dest)
    mcap = _mcap(dest)
    mcap.write_bytes(_apply(mcap.read_bytes(), ops))
    if meta_cut is not None:
        meta = dest / "metadata.yaml"
        meta.write_text(meta.read_text()[:meta_cut])
    return dest


def _clean(r, prefix: str) -> None:
    assert "Traceback" not in r.stderr, r.stderr
    assert r.returncode in (0, 1), (r.returncode, r.stderr)
    for line in r.stderr.splitlines():
        assert line.startswith(prefix), line


def _count(r) -> int:
    for word in r.stdout.split("OK, ")[1:]:
        return int(word.split()[0])
    raise AssertionError(r.stdout)


@fuzz(50)
@given(st.data())
def test_a_damaged_bag_is_refused_in_one_line_or_repaired(plain, tmp_path_factory, data):
    size = _mcap(plain).stat().st_size
    ops = data.draw(damage(size))
    meta_cut = data.draw(st.none() | st.integers(0, 400))
    bag = _damaged_copy(plain, tmp_path_factory.getbasetemp() / "fuzz_plain", ops, meta_cut)
    intact = run_cli(["bag", "check", str(plain)], bag.parent)
    for verb in ("check", "info"):
        r = run_cli(["bag", verb, str(bag)], bag.parent)
        _clean(r, f"ifoadrc bag {verb}: ")
        if verb == "check" and r.returncode:
            assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    r = run_cli(["bag", "repair", str(bag)], bag.parent)
    _clean(r, "ifoadrc bag repair: ")
    leftovers = [p.name for p in bag.iterdir() if p.name.endswith((".repairing", ".tmp"))]
    assert not leftovers, leftovers
    if r.returncode == 0:
        after = run_cli(["bag", "check", str(bag)], bag.parent)
        assert after.returncode == 0, (ops, meta_cut, r.stdout, after.stderr)
        assert _count(after) <= _count(intact)


@fuzz(40)
@given(st.data())
def test_a_damaged_stack_bag_is_scored_up_to_the_damage_or_refused(stack, intact_samples, tmp_path_factory, data):
    size = _mcap(stack).stat().st_size
    ops = data.draw(damage(size))
    bag = _damaged_copy(stack, tmp_path_factory.getbasetemp() / "fuzz_stack", ops, None)
    out = bag.parent / "score_out"
    shutil.rmtree(out, ignore_errors=True)
    r = run_cli(["score", str(bag), "--out", str(out), "--no-figures"], bag.parent)
    _clean(r, "ifoadrc score: ")
    if not (out / "results.json").exists():  # refused: one line
        assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        return
    rows = json.loads((out / "results.json").read_text())["table"]
    assert r.returncode == 1 or rows, r.stdout  # a clean exit scored the step
    assert all(row["samples"] <= intact_samples(stack) for row in rows)


@pytest.fixture(scope="module")
def intact_samples(tmp_path_factory):
    """Samples of the step response scored from the intact stack bag."""
    def samples(bag: Path) -> int:
        out = tmp_path_factory.mktemp("intact")
        assert run_cli(["score", str(bag), "--out", str(out), "--no-figures"], out).returncode == 0
        (row,) = json.loads((out / "results.json").read_text())["table"]
        return row["samples"]
    return functools.lru_cache(samples)


def _summary(bag: Path):
    from mcap.reader import make_reader

    with open(_mcap(bag), "rb") as f:
        return make_reader(f).get_summary()


def test_found_by_fuzzing_a_message_index_pointing_outside_its_chunk_is_rebuilt(plain, tmp_path):
    """The Message Index records carry no CRC: one offset pointing past its chunk made ``bag repair``
    fail with a numpy traceback; now the chunk's own records are walked and every message kept."""
    bag = _damaged_copy(plain, tmp_path / "index", [], None)
    ci = _summary(bag).chunk_indexes[1]
    at = min(ci.message_index_offsets.values()) + 9 + 2 + 4 + 8  # first (log time, offset) pair: the offset
    data = bytearray(_mcap(bag).read_bytes())
    data[at:at + 8] = (10**9).to_bytes(8, "little")
    _mcap(bag).write_bytes(bytes(data))
    r = run_cli(["bag", "repair", str(bag)], tmp_path)
    _clean(r, "ifoadrc bag repair: ")
    assert r.returncode == 0, r.stderr
    after, intact = run_cli(["bag", "check", str(bag)], tmp_path), run_cli(["bag", "check", str(plain)], tmp_path)
    assert after.returncode == 0 and _count(after) == _count(intact), after.stdout + after.stderr


def test_found_by_fuzzing_an_unreadable_metadata_record_is_one_line(plain, tmp_path):
    """A metadata record (data section, no CRC of its own) that is not UTF-8 raised
    UnicodeDecodeError out of ``bag check``; now it is a problem of the bag, reported in one line."""
    bag = _damaged_copy(plain, tmp_path / "meta", [], None)
    mi = _summary(bag).metadata_indexes[0]
    data = bytearray(_mcap(bag).read_bytes())
    data[mi.offset + 9 + 4:mi.offset + 9 + 6] = b"\xff\xfe"  # inside the record's name
    _mcap(bag).write_bytes(bytes(data))
    r = run_cli(["bag", "check", str(bag)], tmp_path)
    _clean(r, "ifoadrc bag check: ")
    assert r.returncode == 1 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert run_cli(["bag", "repair", str(bag)], tmp_path).returncode == 0
    assert run_cli(["bag", "check", str(bag)], tmp_path).returncode == 0
