"""``ifoadrc study NAME --out DIR [options]``: run one of the paper's studies.

Each study is a module with ``main(argv) -> int`` that takes at least ``--out DIR``; the
registry below maps names to modules (imported only when run). Add a study with one line in
``STUDIES`` (or :func:`register` from code).
"""
from __future__ import annotations

import importlib
import sys

# name -> (module with main(argv), one-line help)
STUDIES: dict[str, tuple[str, str]] = {
    "section5": ("ifoadrc_core.reports.section5",
                 "Section V: IO/FO/IFO-ADRC on b/(s(s+a_o)): margins, fair PD, table_1, figures"),
    "section6": ("ifoadrc_core.reports.section6", "Section VI: PMSM speed servo, table_2, plant fit, load, robustness"),
    "observers": ("ifoadrc_core.reports.observers_study", "ESO/ADRC: integral action, Y/U0, b/b0 limits, th_IFO-ESO, bumpless switch, |u/y|"),
}


def register(name: str, module: str, help_: str) -> None:
    """Add (or replace) a study."""
    STUDIES[name] = (module, help_)


def _usage() -> str:
    lines = ["usage: ifoadrc study NAME --out DIR [options]", "", "studies:"]
    lines += [f"  {name:<10} {help_}" for name, (_, help_) in STUDIES.items()]
    lines.append("\n'ifoadrc study NAME --help' shows the options of a study.")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    argv = list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in STUDIES:
        print(f"ifoadrc study: unknown study {name!r}; choose one of {', '.join(STUDIES)}", file=sys.stderr)
        return 2
    return int(importlib.import_module(STUDIES[name][0]).main(rest) or 0)
