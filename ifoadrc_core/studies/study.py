"""``ifoadrc study NAME --out DIR [options]``: run one of the paper's studies.

Each study is a module with ``main(argv) -> int`` that takes at least ``--out DIR``; the
registry below maps names to modules (imported only when run). Add a study with one line in
``STUDIES`` (or :func:`register` from code).
"""
from __future__ import annotations

from .registry import Registry

# name -> (module with main(argv), one-line help)
STUDIES: dict[str, tuple[str, str]] = {
    "section5": ("ifoadrc_core.studies.section5",
                 "Section V: IO/FO/IFO-ADRC on b/(s(s+a_o)): margins, fair PD, table_1, figures"),
    "section6": ("ifoadrc_core.studies.section6", "Section VI: PMSM speed servo, table_2, plant fit, load, robustness"),
    "convergence": ("ifoadrc_core.studies.convergence",
                    "Sections V-VI: distance of every s^r discretization (IRID, Oustaloup; N = 3..12) from the continuous design"),
    "observers": ("ifoadrc_core.studies.observers_study", "ESO/ADRC: integral action, Y/U0, b/b0 limits, th_IFO-ESO, bumpless switch, |u/y|"),
}


def register(name: str, module: str, help_: str) -> None:
    """Add (or replace) a study.

    Parameters
    ----------
    name : str
        ``ifoadrc study NAME``.
    module : str
        Dotted path of a module with ``main(argv) -> int``.
    help_ : str
        One-line help.
    """
    STUDIES[name] = (module, help_)


def main(argv: list[str]) -> int:
    """``ifoadrc study NAME --out DIR [options]``; returns the study's exit code."""
    return Registry("ifoadrc study", "NAME", "--out DIR [options]", "study", "studies", STUDIES).run(argv)
