"""Every node's parameter table, by executable name, and their Markdown rendering (free of rclpy).

``tools/param_tables.py`` prints :func:`parameter_tables`; the documentation embeds that output.
"""
from __future__ import annotations

from .bag_params import RECORDER_SPECS, REPLAY_SPECS
from .controller_params import CONTROLLER_SPECS
from .parameters import MOTOR_FILE, Spec, markdown_table
from .plant_params import PLANT_SPECS

__all__ = ["NODE_SPECS", "parameter_table", "parameter_tables"]

#: executable -> every parameter it declares, in declaration order
NODE_SPECS: dict[str, tuple[Spec, ...]] = {
    "plant": (MOTOR_FILE, *PLANT_SPECS),
    "controller": (MOTOR_FILE, *CONTROLLER_SPECS),
    "recorder": RECORDER_SPECS,
    "replay": REPLAY_SPECS,
}


def parameter_table(node: str) -> str:
    """The Markdown table of one node's parameters.

    Parameters
    ----------
    node : str
        Executable name: ``plant``, ``controller``, ``recorder`` or ``replay``.

    Returns
    -------
    str
        Header row, separator and one row per parameter (no trailing newline).
    """
    if node not in NODE_SPECS:
        raise ValueError(f"node={node!r} is not allowed: choose one of {', '.join(NODE_SPECS)}")
    return markdown_table(NODE_SPECS[node])


def parameter_tables(heading: str = "###") -> str:
    """Every node's table under a heading ``<heading> `<node>` ``, separated by blank lines.

    Parameters
    ----------
    heading : str, optional
        Markdown heading prefix of each node's section.

    Returns
    -------
    str
        The sections in the order of :data:`NODE_SPECS`, ending with a newline.
    """
    return "\n".join(f"{heading} `{node}`\n\n{parameter_table(node)}\n" for node in NODE_SPECS)
