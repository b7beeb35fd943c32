"""A process that hosts one plant and one controller per run, each with its own rclpy context (its
own DDS participant, as two processes of ``ifoadrc stack`` have), so that a test pays the start-up
of Python, rclpy and the numba kernels once for many runs.

``python test/loop_host.py`` reads one JSON line per run on stdin, ``{"plant": {...},
"controller": {...}}`` (parameter values, e.g. ``stack._stack_values``), builds fresh nodes in
fresh contexts, spins each in its own thread until the plant stops and answers one JSON line
``{"code": plant exit code or null, "counts": plant counters, "controller_steps": measurements the
controller answered}``. The run's nodes are destroyed when the next line arrives (or at the end
of stdin, where the host ends): the caller first checks that its subscribers received everything,
so the nodes' ``close`` (a flush, which waits up to a periodic DDS heartbeat, about 3 s) is not
called.
"""
from __future__ import annotations

import json
import sys
import threading
from typing import Any

#: longest wall time of one run (the test's runs take well under a second)
RUN_TIMEOUT_S = 25.0


def _spin(executor, stop) -> None:
    while not stop.done():
        executor.spin_until_future_complete(stop, timeout_sec=0.1)


def _run(values: dict[str, dict[str, Any]], hosts: list) -> dict[str, Any]:
    """One run of a fresh plant and controller with ``values`` (appended to ``hosts`` as
    ``(context, node, executor, stop, thread)``, the plant first); the plant's exit code and counters."""
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future

    from ifoadrc_ros.controller import ControllerNode
    from ifoadrc_ros.plant import PlantNode

    for cls, name in ((PlantNode, "plant"), (ControllerNode, "controller")):
        ctx = Context()
        rclpy.init(args=[], context=ctx, signal_handler_options=SignalHandlerOptions.NO)
        stop = Future()
        hosts.append((ctx, None, None, stop, None))
        node = cls(stop, context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in values[name].items()])
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        thread = threading.Thread(target=_spin, args=(ex, stop), daemon=True)
        hosts[-1] = (ctx, node, ex, stop, thread)
        thread.start()
    _, plant, _, plant_stop, plant_thread = hosts[0]
    plant_thread.join(timeout=RUN_TIMEOUT_S)
    return {"code": plant_stop.result() if plant_stop.done() else None, "counts": dict(plant.counts),
            "controller_steps": hosts[1][1].steps}


def _teardown(hosts: list) -> None:
    """Stop, destroy and shut down the nodes and contexts of one run."""
    import rclpy

    for _, _, _, stop, _ in hosts:
        if not stop.done():
            stop.set_result(0)
    for ctx, node, ex, _, thread in hosts:
        if thread is not None:
            thread.join(timeout=5.0)
            ex.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    hosts.clear()


def main() -> int:
    """Answer one JSON line per JSON line of stdin."""
    hosts: list = []
    try:
        for line in sys.stdin:
            if line.strip():
                _teardown(hosts)
                print(json.dumps(_run(json.loads(line), hosts)), flush=True)
    finally:
        _teardown(hosts)
    return 0


if __name__ == "__main__":
    sys.exit(main())
