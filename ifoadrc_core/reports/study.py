"""``ifoadrc study NAME --out DIR [options]``: run one of the paper's studies.

Each study is a module with ``main(argv) -> int`` that takes at least ``--out DIR``; the
registry below maps names to modules (imported only when run). Add a study with one line in
``STUDIES`` (or :func:`register` from code).
"""
from __future__ import annotations

from ._dispatch import Registry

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


def main(argv: list[str]) -> int:
    return Registry("ifoadrc study", "NAME", "--out DIR [options]", "study", "studies", STUDIES).run(argv)
