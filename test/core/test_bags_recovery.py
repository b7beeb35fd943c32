"""Truncated and corrupt bags: tolerant reading, repair, and one-line errors for bad input."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from ifoadrc_core.bags import BagError, open_bag, repair_bag
from ifoadrc_ros.cli import main as cli
from bag_messages import write_bag


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    return write_bag(tmp_path_factory.mktemp("src") / "run", n=2000)


def _chunks(source: Path):
    """(record end offset, message count) of every chunk of the intact file."""
    with open(source / "run_0.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    out = []
    for ci in summary.chunk_indexes:
        with open(source / "run_0.mcap", "rb") as f:
            reader = make_reader(f)
            count = sum(1 for _ in reader.iter_messages(starting_at=ci.message_start_time,
                                                         ending_at=ci.message_end_time))
        out.append((ci.chunk_start_offset + ci.chunk_length, count))
    return out


def _copy(source: Path, dest: Path, cut: int | None = None, metadata: bool = False) -> Path:
    dest.mkdir()
    data = (source / "run_0.mcap").read_bytes()
    (dest / "run_0.mcap").write_bytes(data if cut is None else data[:cut])
    if metadata:
        shutil.copy(source / "metadata.yaml", dest / "metadata.yaml")
    return dest


def test_every_complete_chunk_survives_any_truncation(source, tmp_path):
    chunks = _chunks(source)
    ends = [end for end, _ in chunks]
    assert sum(n for _, n in chunks) == 2000 + 1000 + 20 + 1 and len(chunks) > 8
    cuts = sorted({e + d for e in ends[:: max(1, len(ends) // 6)] for d in (-1, 0, 1, 9, 500)})
    for k, cut in enumerate(cuts):
        bag = _copy(source, tmp_path / f"cut{k}", cut)
        expected = sum(n for end, n in chunks if end <= cut)
        with pytest.raises(BagError, match="truncated"):
            open_bag(bag)
        with open_bag(bag, tolerant=True) as b:
            assert b.message_count == expected, cut
            assert sum(1 for _ in b.messages()) == expected
        report = repair_bag(bag)
        assert report.action == "rewritten" and report.message_count == expected
        assert (bag / "run_0.mcap.damaged").exists()
        with AnyReader([bag]) as reader:
            assert reader.message_count == expected
            assert sum(1 for _ in reader.messages()) == expected
        assert repair_bag(bag).action == "none"


def test_a_corrupt_chunk_is_skipped_and_the_rest_kept(source, tmp_path):
    chunks = _chunks(source)
    bag = _copy(source, tmp_path / "flip", metadata=True)
    data = bytearray((bag / "run_0.mcap").read_bytes())
    victim_end, victim_count = chunks[3]
    pos = victim_end - 50  # inside the compressed data of chunk 3
    data[pos:pos + 8] = bytes(8)
    (bag / "run_0.mcap").write_bytes(bytes(data))
    with open_bag(bag) as b:  # the summary is intact: the damage shows when the chunk is read
        with pytest.raises(BagError, match=r"chunk at offset \d+ (: CRC mismatch|does not)"):
            b.series("/plant/state")
        full = {t: i.message_count for t, i in b.topics.items()}
        kept = b.read_series(list(full), skip_damaged=True)
        assert sum(len(v) for v in kept.values()) == sum(full.values()) - victim_count
        assert b.problems[-1].endswith("(chunk left out)")
    report = repair_bag(bag, backup=False)
    assert report.message_count == sum(n for _, n in chunks) - victim_count
    assert any("chunk at offset" in p for p in report.problems)
    assert not (bag / "run_0.mcap.damaged").exists()
    with open_bag(bag) as b:
        assert b.complete and b.message_count == report.message_count


def test_a_corrupt_schema_record_is_repaired_from_the_summary(source, tmp_path, capsys):
    bag = _copy(source, tmp_path / "schema", metadata=True)
    data = bytearray((bag / "run_0.mcap").read_bytes())
    data[3000:3008] = b"garbage!"  # inside a schema's comment text, outside every chunk
    (bag / "run_0.mcap").write_bytes(bytes(data))
    report = repair_bag(bag)
    assert report.action == "rewritten" and "data section CRC mismatch" in report.problems[0]
    assert cli(["bag", "check", str(bag)]) == 0
    assert "OK, 3021 messages" in capsys.readouterr().out


def test_missing_metadata_is_rebuilt_from_the_mcap_file(source, tmp_path):
    bag = _copy(source, tmp_path / "nometa")
    with open_bag(bag) as b:
        assert b.problems == [f"{bag / 'metadata.yaml'}: missing"]
    assert repair_bag(bag).action == "metadata"
    original = (source / "metadata.yaml").read_text()
    assert (bag / "metadata.yaml").read_text() == original
    with open_bag(bag) as b:
        assert b.complete


def _one_line_error(capsys, argv, *needles) -> str:
    assert cli(argv) != 0
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def test_bad_input_gives_one_line_naming_the_file(source, tmp_path, capsys):
    missing = tmp_path / "nope"
    _one_line_error(capsys, ["bag", "check", str(missing)], str(missing), "no such file")
    empty_dir = tmp_path / "emptydir"
    empty_dir.mkdir()
    _one_line_error(capsys, ["bag", "info", str(empty_dir)], str(empty_dir), "not a bag")
    empty = _copy(source, tmp_path / "empty", cut=0, metadata=True)
    _one_line_error(capsys, ["bag", "check", str(empty)], "run_0.mcap", "file is empty")
    _one_line_error(capsys, ["bag", "repair", str(empty)], "run_0.mcap", "file is empty")
    cut = _copy(source, tmp_path / "cut", cut=20000, metadata=True)
    _one_line_error(capsys, ["bag", "check", str(cut)], "run_0.mcap", "truncated",
                    "ifoadrc bag repair")
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "x.mcap").write_bytes(b"PK\x03\x04 not an mcap file at all" * 10)
    _one_line_error(capsys, ["bag", "check", str(garbage)], "x.mcap", "not an MCAP file")
    _one_line_error(capsys, ["bag", "repair", str(garbage)], "x.mcap", "not an MCAP file")
    for name, text, needle in (("badyaml", "rosbag2_bagfile_information: [unclosed", "invalid YAML"),
                               ("blank", "", "file is empty"),
                               ("other", "foo: 1\n", "not a rosbag2 metadata file")):
        bag = _copy(source, tmp_path / name)
        (bag / "metadata.yaml").write_text(text)
        _one_line_error(capsys, ["bag", "check", str(bag)], "metadata.yaml", needle)
    lost = _copy(source, tmp_path / "lost", metadata=True)
    (lost / "run_0.mcap").unlink()
    _one_line_error(capsys, ["bag", "check", str(lost)], "run_0.mcap",
                    "listed in metadata.yaml but missing")
    chunk_end = _chunks(source)[2][0]
    for name, pos, needle in (("crc", chunk_end - 40, "chunk at offset"),
                              ("schema", 3000, "data section CRC mismatch")):
        flip = _copy(source, tmp_path / name, metadata=True)
        data = bytearray((flip / "run_0.mcap").read_bytes())
        data[pos:pos + 8] = bytes(8)
        (flip / "run_0.mcap").write_bytes(bytes(data))
        _one_line_error(capsys, ["bag", "check", str(flip)], "run_0.mcap", needle)


def test_bag_without_the_needed_topics(source):
    with open_bag(source) as bag:
        with pytest.raises(BagError) as err:
            bag.require(["/plant/state", "/speed_ref", "/nothing"])
    message = str(err.value)
    assert "\n" not in message and str(source) in message
    assert "no messages on /speed_ref, /nothing" in message


def test_the_installed_command_reports_without_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ifoadrc_ros.cli", "bag", "check",
                           str(tmp_path / "absent")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and proc.stdout == ""
    assert proc.stderr.strip() == f"ifoadrc bag check: {tmp_path / 'absent'}: no such file or directory"
