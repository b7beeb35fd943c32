"""One dispatcher for command registries (the ``ifoadrc`` command and ``ifoadrc study``).

A registry maps a name to ``(module, one-line help)``; the module has ``main(argv) -> int`` and
is imported only when its name runs, so commands that need no ROS never import rclpy.
"""
from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass


@dataclass(frozen=True)
class Registry:
    """A named set of subcommands: ``prog METAVAR ARGS`` runs ``entries[METAVAR]``."""

    prog: str          # e.g. "ifoadrc study"
    metavar: str       # e.g. "NAME"
    args: str          # e.g. "--out DIR [options]"
    noun: str          # e.g. "study"
    plural: str        # e.g. "studies"
    entries: dict[str, tuple[str, str]]  # name -> (module with main(argv), one-line help)

    def usage(self) -> str:
        width = max((len(n) for n in self.entries), default=0) + 2
        lines = [f"usage: {self.prog} {self.metavar} {self.args}", "", f"{self.plural}:"]
        lines += [f"  {name:<{width}}{help_}" for name, (_, help_) in self.entries.items()]
        lines.append(f"\n'{self.prog} {self.metavar} --help' shows the options of a {self.noun}.")
        return "\n".join(lines)

    def run(self, argv: list[str]) -> int:
        """Run ``entries[argv[0]]`` with the remaining arguments; help exits 0, misuse 2."""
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
