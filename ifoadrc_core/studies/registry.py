"""Command registries: the ``ifoadrc`` command and ``ifoadrc study`` dispatch through one class.

A registry maps a name to ``(module, one-line help)``; the module has ``main(argv) -> int`` and
is imported only when its name runs, so commands that need no ROS never import rclpy.
"""
from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass

__all__ = ["Registry"]


@dataclass(frozen=True)
class Registry:
    """A named set of subcommands: ``prog METAVAR ARGS`` runs ``entries[METAVAR]``.

    Parameters
    ----------
    prog : str
        Program name printed in the usage line, e.g. ``"ifoadrc study"``.
    metavar : str
        Placeholder of the subcommand name, e.g. ``"NAME"``.
    args : str
        Placeholder of the subcommand's arguments, e.g. ``"--out DIR [options]"``.
    noun, plural : str
        What a subcommand is called in messages, e.g. ``"study"`` / ``"studies"``.
    entries : dict[str, tuple[str, str]]
        Name -> (dotted module path with ``main(argv) -> int``, one-line help).
    """

    prog: str
    metavar: str
    args: str
    noun: str
    plural: str
    entries: dict[str, tuple[str, str]]

    def usage(self) -> str:
        """The usage text: the usage line and one line per entry with its help.

        Returns
        -------
        str
            Multi-line usage text (no trailing newline).
        """
        width = max((len(n) for n in self.entries), default=0) + 2
        lines = [f"usage: {self.prog} {self.metavar} {self.args}", "", f"{self.plural}:"]
        lines += [f"  {name:<{width}}{help_}" for name, (_, help_) in self.entries.items()]
        lines.append(f"\n'{self.prog} {self.metavar} --help' shows the options of a {self.noun}.")
        return "\n".join(lines)

    def run(self, argv: list[str]) -> int:
        """Run ``entries[argv[0]]`` with the remaining arguments.

        Parameters
        ----------
        argv : list[str]
            The subcommand name followed by its arguments.

        Returns
        -------
        int
            The subcommand's exit code; 0 after ``-h``/``--help``, 2 with no arguments or an
            unknown name (one line on stderr).
        """
        argv = list(argv)
        if not argv or argv[0] in ("-h", "--help"):
            print(self.usage())
            return 0 if argv else 2
        name, rest = argv[0], argv[1:]
        if name not in self.entries:
            print(f"{self.prog}: unknown {self.noun} {name!r}; choose one of {', '.join(self.entries)}",
                  file=sys.stderr)
            return 2
        return int(importlib.import_module(self.entries[name][0]).main(rest) or 0)
