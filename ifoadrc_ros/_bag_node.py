"""``main`` of the bag nodes (``recorder``, ``replay``): both run their own loop, not a spin.

rclpy's signal handlers are disabled (after SIGTERM they shut the context down under a waiting
SingleThreadedExecutor, which then raises from its wait set, see ``_runtime.py``): SIGINT/SIGTERM
only set ``stop`` (``_signals.STOP``, async-signal-safe), the node's loop ends at its next check, and
the node is closed while the context is still valid (the recorder drains what is queued and
finalizes its bag there, on every path), destroyed, and rclpy shut down. Bad input raises
``SystemExit("<one line>")`` in the node: printed to stderr, exit code 2; so are ROS arguments,
parameter files and overrides that ``cli_checks.check_ros_args`` or rclpy refuses.
"""
from __future__ import annotations

import sys
from typing import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ifoadrc_core.validation import cap_message

from ._runtime import ROS_INPUT_ERRORS, check_arguments, wants_help
from ._signals import STOP, StopFlag
from .parameters import Spec, help_text

__all__ = ["run_bag_node"]


def run_bag_node(factory: Callable[[], Node], work: Callable[[Node, object, StopFlag], None],
                 argv: Sequence[str] | None = None, usage: tuple[str, str, Sequence[Spec]] | None = None) -> int:
    """``main`` of a bag node: init, ``node = factory()``, ``work(node, executor, stop)``, then close, destroy,
    shut down.

    Parameters
    ----------
    factory : callable
        Builds the node (``SystemExit("<one line>")`` on bad input: printed, exit code 2).
    work : callable
        ``work(node, executor, stop)``: the node's loop, until ``stop`` (a ``StopFlag``
        set by SIGINT/SIGTERM) is set or the work is done; may return the exit code.
    argv : sequence of str, optional
        Command line (default ``sys.argv``).
    usage : tuple, optional
        ``(executable, summary, specs)``: ``-h``/``--help`` prints the parameters instead of running.

    Returns
    -------
    int
        Exit code.
    """
    args = list(sys.argv if argv is None else argv)
    label = usage[0] if usage is not None else "node"
    if usage is not None and not check_arguments((usage[0],), args):
        return 2
    try:
        if usage is not None and wants_help(args):
            print(help_text(*usage))
            return 0
        stop = STOP.install()
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except ROS_INPUT_ERRORS as exc:  # rcl cannot parse the ROS arguments
        STOP.restore()
        print(cap_message(f"{label}: {exc}"), file=sys.stderr)
        return 2
    node = None
    code = 0
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        code = work(node, executor, stop) or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ROS_INPUT_ERRORS as exc:  # a parameter override rclpy refuses (type, name)
        print(cap_message(f"{label}: {exc}"), file=sys.stderr)
        return 2
    except SystemExit as exc:
        if isinstance(exc.code, int) or exc.code is None:
            raise
        print(cap_message(str(exc)), file=sys.stderr)
        return 2
    finally:
        if node is not None:
            summary = node.close() if hasattr(node, "close") else ""
            if summary:
                print(summary, flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
        STOP.restore()
    return code
