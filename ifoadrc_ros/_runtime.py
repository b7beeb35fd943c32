"""Process runtime shared by the node executables: init, signals, executor, clean shutdown.

rclpy behaviour this module works around:

* ``rclpy.experimental.EventsExecutor.spin()`` ignores SIGINT/SIGTERM (rclpy's own signal
  handler shuts the context down, the events executor never notices and the process hangs);
  ``SingleThreadedExecutor`` raises from inside its wait set after SIGTERM. So rclpy's handlers
  are disabled, the signals only set ``_signals.STOP`` (async-signal-safe: see ``_signals``), and
  the executor spins in slices of ``SPIN_SLICE_S``; between two slices the loop turns a set flag
  into the stop future's result, so a signal is served even when no message arrives.
* Callbacks taking message info crash the events executor; the nodes use message-only
  callbacks (raw bytes on the loop topics).

:func:`run_nodes` is the ``main`` of every node executable: ``rclpy.init`` with the ROS
arguments, build the nodes, spin until a signal or a node completes the stop future with an
exit code, then destroy every node and shut down on every path.
"""
from __future__ import annotations

import os
import sys
from typing import Callable, Sequence

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from ifoadrc_core.validation import cap_message

from ._signals import STOP
from .cli_checks import check_ros_args
from .parameters import MOTOR_FILE, help_text

__all__ = ["run_nodes", "make_executor", "EXECUTORS", "SPIN_SLICE_S", "request_stop", "wants_help", "node_main",
           "diagnostics_message", "set_fifo_priority", "check_arguments", "ROS_INPUT_ERRORS"]

EXECUTORS = ("events", "single")
SPIN_SLICE_S = 0.2


def make_executor(kind: str | None = None):
    """The executor the nodes spin in.

    Parameters
    ----------
    kind : str, optional
        ``events`` (default; ``rclpy.experimental.EventsExecutor``) or ``single``
        (``SingleThreadedExecutor``); the environment variable ``IFOADRC_EXECUTOR`` overrides.

    Returns
    -------
    rclpy.executors.Executor
    """
    kind = kind or os.environ.get("IFOADRC_EXECUTOR", "events")
    if kind not in EXECUTORS:
        raise ValueError(f"executor={kind!r} is not allowed: choose one of {', '.join(EXECUTORS)}")
    return EventsExecutor() if kind == "events" else SingleThreadedExecutor()


def wants_help(argv: Sequence[str]) -> bool:
    """Whether ``-h``/``--help`` is among the non-ROS arguments (those before ``--ros-args``).

    Parameters
    ----------
    argv : sequence of str
        ``sys.argv`` of a node executable.

    Returns
    -------
    bool
    """
    return any(a in ("-h", "--help") for a in remove_ros_args(list(argv))[1:])


def request_stop(stop: Future, code: int = 0) -> None:
    """Complete the stop future with an exit code (the first request wins).

    Parameters
    ----------
    stop : rclpy.task.Future
    code : int, optional
        Exit code of the process.
    """
    if not stop.done():
        stop.set_result(int(code))


#: what rclpy raises for a bad ROS argument, parameter file, override or name (shown as one line)
ROS_INPUT_ERRORS = (ParameterException, NameValidationException, _rclpy.RCLError)


def check_arguments(executables: Sequence[str], args: Sequence[str]) -> bool:
    """Check a node process's ``--ros-args`` before rclpy reads them (``cli_checks.check_ros_args``):
    warnings and a refusal are printed as one line each on stderr.

    Parameters
    ----------
    executables : sequence of str
        The process's nodes (keys of ``tables.NODE_SPECS``).
    args : sequence of str
        The command line.

    Returns
    -------
    bool
        False when refused (the caller exits with code 2).
    """
    label = "+".join(executables)
    try:
        warnings = check_ros_args(executables, args)
    except ValueError as exc:
        print(cap_message(f"{label}: {exc}"), file=sys.stderr)
        return False
    for w in warnings:
        print(cap_message(f"{label}: warning: {w}"), file=sys.stderr)
    return True


def run_nodes(factory: Callable[[Future], Sequence[Node]], argv: Sequence[str] | None = None,
              executor: str | None = None, executables: Sequence[str] = ()) -> int:
    """Run nodes in one executor until a signal or a stop request.

    Init rclpy with ``argv`` (ROS arguments included), build ``factory(stop)``'s nodes, spin them
    until SIGINT/SIGTERM or ``request_stop(stop, code)``; every node is closed, destroyed and
    rclpy shut down on every path.

    Parameters
    ----------
    factory : callable
        ``factory(stop) -> nodes``.
    argv : sequence of str, optional
        Command line (default ``sys.argv``).
    executor : str, optional
        See :func:`make_executor`.
    executables : sequence of str, optional
        The nodes' tables (``tables.NODE_SPECS`` keys): the ROS arguments are checked against them
        first (:func:`check_arguments`).

    Returns
    -------
    int
        The requested exit code (after a signal: the largest ``exit_code`` attribute of a node, 0
        when none has one; 2 for a refused ROS argument, parameter file or override, one line on stderr).
    """
    args = list(sys.argv if argv is None else argv)
    label = "+".join(executables) or "node"
    if executables and not check_arguments(executables, args):
        return 2
    STOP.install()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except ROS_INPUT_ERRORS as exc:
        STOP.restore()
        print(cap_message(f"{label}: {exc}"), file=sys.stderr)
        return 2
    stop = Future()
    nodes: list[Node] = []
    ex = None
    try:
        if STOP.is_set():  # a signal during the imports and rclpy.init: no node to build
            return 0
        try:
            nodes = list(factory(stop))
        except ROS_INPUT_ERRORS as exc:
            print(cap_message(f"{label}: {exc}"), file=sys.stderr)
            return 2
        except ValueError as exc:  # a start set a node refuses (configuration, stability): one line
            print(cap_message(f"{label}: {exc}"), file=sys.stderr)
            return 1
        ex = make_executor(executor)
        for node in nodes:
            ex.add_node(node)
        while not stop.done():
            if STOP.is_set():
                request_stop(stop, 0)
                break
            ex.spin_until_future_complete(stop, timeout_sec=SPIN_SLICE_S)
        # a clean stop of a node that recorded a fault (its ``exit_code``, e.g. the watchdog's) ends with it
        return int(stop.result()) or max((int(getattr(n, "exit_code", 0)) for n in nodes), default=0)
    finally:
        for node in nodes:
            close = getattr(node, "close", None)
            if close is not None:
                try:
                    close()
                except Exception as exc:  # a failing close must not keep the others alive
                    print(f"{node.get_name()}: close failed: {exc}", file=sys.stderr)
        if ex is not None:
            ex.shutdown(timeout_sec=1.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        STOP.restore()


def node_main(executable: str, summary: str, specs, node_class, argv: Sequence[str] | None = None) -> int:
    """``main`` of a node executable: ``--help`` lists the parameters, else run one node.

    Parameters
    ----------
    executable : str
        Name after ``ros2 run ifoadrc_ros``.
    summary : str
        What the node does (for ``--help``).
    specs : sequence of Spec
        The node's parameter table (``motor_file`` is listed first).
    node_class : type
        ``node_class(stop)`` builds the node.
    argv : sequence of str, optional
        Command line (default ``sys.argv``).

    Returns
    -------
    int
        Exit code.
    """
    args = list(sys.argv if argv is None else argv)
    if not check_arguments((executable,), args):
        return 2
    try:
        helped = wants_help(args)
    except ROS_INPUT_ERRORS as exc:  # rcl cannot parse the ROS arguments
        print(cap_message(f"{executable}: {exc}"), file=sys.stderr)
        return 2
    if helped:
        print(help_text(executable, summary, (MOTOR_FILE, *specs)))
        return 0

    def build(stop: Future) -> list[Node]:
        try:
            return [node_class(stop)]
        except ValueError as exc:  # a parameter the node cannot start with: one line, no traceback
            raise SystemExit(cap_message(f"{executable}: {exc}")) from None

    return run_nodes(build, args)


def diagnostics_message(node: Node, what: str, values: dict, warn: str = "", message: str = "ok", error: str = ""):
    """A ``/diagnostics`` DiagnosticArray with one status ``<node>: <what>``.

    Parameters
    ----------
    node : rclpy.node.Node
    what : str
        Status name after the node's name.
    values : dict
        Key/value pairs (values converted with ``str``).
    warn : str, optional
        Non-empty: level WARN with this message.
    message : str, optional
        Message of an OK status.
    error : str, optional
        Non-empty: level ERROR with this message (over ``warn``).

    Returns
    -------
    diagnostic_msgs.msg.DiagnosticArray
    """
    level = DiagnosticStatus.ERROR if error else DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
    st = DiagnosticStatus(level=level, hardware_id="ifoadrc", name=f"{node.get_fully_qualified_name()}: {what}",
                          message=error or warn or message)
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[st])
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


def set_fifo_priority(node: Node, priority: int) -> None:
    """SCHED_FIFO for the calling thread; a refusal is logged, not raised.

    Parameters
    ----------
    node : rclpy.node.Node
        Logs a refusal.
    priority : int
        1..99; 0 leaves the scheduling alone.
    """
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        except (OSError, AttributeError) as exc:
            node.get_logger().warning(f"realtime.priority={priority}: SCHED_FIFO refused ({exc}); normal scheduling")
