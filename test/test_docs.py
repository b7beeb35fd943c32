"""The README and docs/ against the code: generated parameter tables, shown commands, links.

- the ``params/NODE`` blocks of docs/ros.md equal what the nodes' ``Spec`` tables generate now;
- every command shown in a code block of README.md or docs/*.md runs at least with ``--help``;
- every relative link (and its ``#anchor``) points to an existing file (and heading);
- the headline numbers of the README appear on the pages they link to.
"""
from __future__ import annotations

import importlib.util
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "tools" / "gen_docs.py").is_file())
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUN_JOBS = ("main", "test", "bench")


def _gen_docs():
    spec = importlib.util.spec_from_file_location("gen_docs", ROOT / "tools" / "gen_docs.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["gen_docs"] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


# -- (a) generated parameter tables ------------------------------------------------------------


def test_parameter_tables_in_the_docs_equal_the_spec_tables():
    gen = _gen_docs()
    problems = gen.check(ROOT)
    assert not problems, "\n".join(problems)
    names = {b.name for b in gen.all_blocks(ROOT)}
    assert {"params/controller", "params/plant"} <= names


def test_check_reports_a_drifted_table(tmp_path):
    gen = _gen_docs()
    (tmp_path / "docs").mkdir()
    text = (ROOT / "docs" / "ros.md").read_text()
    end = text.index("<!-- END generated: params/controller -->")
    text = text[:end - 1] + " (edited by hand)\n" + text[end:]  # the table's last row drifts
    (tmp_path / "docs" / "ros.md").write_text(text)
    (tmp_path / "README.md").write_text("")
    problems = gen.check(tmp_path)
    assert len(problems) == 1 and "params/controller" in problems[0] and "(edited by hand)" in problems[0]


def test_blocks_are_rewritten_between_their_markers_only():
    gen = _gen_docs()
    text = ("a\n<!-- BEGIN generated: x/y -->\nold\n<!-- END generated: x/y -->\nb\n"
            "<!-- BEGIN generated: z -->\nkeep\n<!-- END generated: z -->\n")
    out = gen.replace_blocks(text, {"x/y": gen.render("_prov_", "new")})
    assert out == ("a\n<!-- BEGIN generated: x/y -->\n_prov_\n\nnew\n<!-- END generated: x/y -->\nb\n"
                   "<!-- BEGIN generated: z -->\nkeep\n<!-- END generated: z -->\n")
    (block,) = [b for b in gen.blocks(out) if b.name == "x/y"]
    assert block.provenance == "_prov_" and block.content == "new"


def test_every_generated_block_states_its_command_and_commit():
    gen = _gen_docs()
    for b in gen.all_blocks(ROOT):
        assert gen.kind(b.name) != "unknown", f"{b.page.name}: block {b.name}: unknown source"
        assert re.match(r"_(Generated|Written) .*`[^`]+`.* commit `[0-9a-f]{7,}`", b.provenance), \
            f"{b.page.name}: block {b.name} does not state its command and commit: {b.provenance!r}"


def test_bench_log_is_split_by_benchmark():
    gen = _gen_docs()
    log = "[setup] x\n== bench/bench_a.py\n| t |\n|---|\n== bench/bench_b.py\nplain 1\n"
    assert gen.split_bench_log(log) == {"bench/bench_a": "| t |\n|---|", "bench/bench_b": "plain 1"}


# -- (b) every shown command runs -----------------------------------------------------------------


_GENERATED = re.compile(r"<!-- BEGIN generated: ([\w./-]+) -->\n.*?<!-- END generated: \1 -->", re.S)


def _code_lines(text: str) -> list[str]:
    """Lines of the fenced code blocks, continuation lines (trailing backslash) joined."""
    lines, inside, pending = [], False, ""
    for raw in text.splitlines():
        if raw.lstrip().startswith("```"):
            inside = not inside
            continue
        if not inside:
            continue
        line = pending + raw.strip()
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        pending = ""
        lines.append(line)
    return lines


def _strip(line: str) -> list[str]:
    """The words of a shell line without prompt, comment and leading VAR=value assignments."""
    line = line.removeprefix("$ ")
    try:
        words = shlex.split(line, comments=True)
    except ValueError:
        return []
    while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", words[0]):
        words = words[1:]
    if "&&" in words:  # `source ... && export ...` and similar: the last command
        words = words[len(words) - words[::-1].index("&&"):]
    return words


def _node_module(exe: str) -> str:
    """The module a ``ros2 run ifoadrc_ros EXE`` launcher runs (tools/ros2run/EXE)."""
    launcher = ROOT / "tools" / "ros2run" / exe
    assert launcher.is_file(), f"ros2 run ifoadrc_ros {exe}: no launcher tools/ros2run/{exe}"
    m = re.search(r"-m (ifoadrc_ros\.\w+)", launcher.read_text())
    assert m, f"tools/ros2run/{exe} names no module"
    return m[1]


def shown_commands() -> dict[tuple[str, ...], list[str]]:
    """``--help`` invocation -> the page lines that show it (bash tools/run.sh lines excluded)."""
    found: dict[tuple[str, ...], list[str]] = {}
    for page in PAGES:
        text = _GENERATED.sub("", page.read_text())  # generated blocks hold program output, not commands
        for line in _code_lines(text):
            words = _strip(line)
            where = f"{page.relative_to(ROOT)}: {line}"
            if not words:
                continue
            if words[0] == "ifoadrc":
                verbs = []
                for w in words[1:3]:
                    if not re.fullmatch(r"[a-z][a-z0-9_]*", w):
                        break
                    verbs.append(w)
                argv = ("console", "ifoadrc", *verbs, "--help")
            elif words[:3] == ["ros2", "run", "ifoadrc_ros"]:
                argv = ("module", _node_module(words[3]), "--help")
            elif words[0] in (".venv/bin/python", "python", "python3") and len(words) > 1 \
                    and re.match(r"(bench|tools)/\w+\.py$", words[1]):
                argv = ("script", str(ROOT / words[1]), "--help")
            elif words[:2] == ["bash", "tools/run.sh"]:
                assert len(words) > 2 and words[2] in RUN_JOBS, f"{where}: job must be one of {RUN_JOBS}"
                continue
            else:
                continue
            found.setdefault(argv, []).append(where)
    return found


#: runs every --help call in ONE process, so the heavy imports (scipy, rclpy) are paid once
RUNNER = r"""
import contextlib, importlib.metadata, io, json, runpy, sys
out = []
for kind, target, *args in json.loads(sys.stdin.read()):
    err = io.StringIO()
    sys.argv = [target, *args]
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            if kind == "console":
                (ep,) = importlib.metadata.entry_points(group="console_scripts", name=target)
                code = ep.load()()
            elif kind == "module":
                runpy.run_module(target, run_name="__main__", alter_sys=True)
                code = 0
            else:
                runpy.run_path(target, run_name="__main__")
                code = 0
    except SystemExit as exc:
        code = exc.code
    except BaseException as exc:  # noqa: BLE001 - reported, not raised
        code, err = 1, io.StringIO(f"{type(exc).__name__}: {exc}")
    code = 0 if code is None else code if isinstance(code, int) else 1
    out.append([code, err.getvalue()[-300:]])
print(json.dumps(out))
"""


def test_every_shown_command_runs_with_help(tmp_path):
    commands = shown_commands()
    verbs = {argv[2] for argv in commands if argv[:2] == ("console", "ifoadrc") and argv[2] != "--help"}
    assert {"stack", "param", "score", "study", "bag", "experiment", "accuracy"} <= verbs, verbs
    calls = list(commands)
    proc = subprocess.run([sys.executable, "-c", RUNNER], input=json.dumps(calls), cwd=tmp_path,
                          capture_output=True, text=True, timeout=28, env={**os.environ, "MPLBACKEND": "Agg"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = dict(zip(calls, json.loads(proc.stdout.strip().splitlines()[-1])))
    failed = [f"{' '.join(call[1:])} -> exit {code}: {err.strip()}\n  shown in " + "\n  shown in ".join(commands[call])
              for call, (code, err) in results.items() if code != 0]
    assert not failed, "\n".join(failed)


def test_run_sh_jobs_shown_exist():
    text = (ROOT / "tools" / "run.sh").read_text()
    for job in RUN_JOBS:
        assert re.search(rf"^\s*{job}\)", text, re.M), f"tools/run.sh has no job {job}"
    readme = (ROOT / "README.md").read_text()
    quick = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    shown = [_strip(line) for line in _code_lines(quick)]
    assert shown == [["bash", "tools/run.sh", "main"], ["bash", "tools/run.sh", "test"]]


# -- (c) links ----------------------------------------------------------------------------------


LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")


def _prose(text: str) -> str:
    """``text`` without fenced code blocks and inline code spans."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    text = heading.strip().lower().replace("`", "")
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", page.read_text(), flags=re.S | re.M)
    slugs: set[str] = set()
    for m in re.finditer(r"^#{1,6} (.+)$", text, re.M):
        slug, n = _slug(m[1]), 1
        while slug in slugs:  # GitHub numbers repeated headings
            slug = f"{_slug(m[1])}-{n}"
            n += 1
        slugs.add(slug)
    return slugs


def test_every_relative_link_resolves():
    broken = []
    for page in PAGES:
        for target in LINK.findall(_prose(page.read_text())):
            if re.match(r"[a-z]+:", target):
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}: no such file")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                broken.append(f"{page.relative_to(ROOT)}: {target}: no heading with that anchor in {dest.name}")
    assert not broken, "\n".join(broken)


def test_every_docs_page_is_linked_from_the_readme():
    readme = (ROOT / "README.md").read_text()
    missing = [p.name for p in PAGES[1:] if f"docs/{p.name}" not in readme]
    assert not missing, missing


# -- (d) headline numbers -----------------------------------------------------------------------


NUMBER = re.compile(r"(?<![\w.])\d+(?:[.,]\d+)+|(?<![\w.])\d{2,}(?![\w.])")


def test_headline_numbers_are_the_ones_the_docs_show():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Headline results", 1)[1].split("\n## ", 1)[0]
    bullets = re.split(r"\n(?=- )", section)
    missing = []
    for bullet in bullets:
        if not bullet.startswith("- "):
            continue
        links = [t for t in LINK.findall(bullet) if not re.match(r"[a-z]+:", t)]
        assert links, f"headline without a link: {bullet[:60]}"
        shown = " ".join((ROOT / t.partition("#")[0]).read_text() for t in links)
        text = LINK.sub("", bullet)
        for number in NUMBER.findall(text):
            if number not in shown:
                missing.append(f"{number} (in '{bullet[2:50]}...') is not on {', '.join(links)}")
    assert not missing, "\n".join(missing)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_markers_are_balanced(page):
    text = re.sub(r"`[^`\n]*`", "", page.read_text())
    begins = re.findall(r"<!-- BEGIN generated: ([\w./-]+) -->", text)
    ends = re.findall(r"<!-- END generated: ([\w./-]+) -->", text)
    assert begins == ends, f"{page.name}: unbalanced generated markers"
