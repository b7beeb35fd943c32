"""Print every ``/diagnostics`` status as one JSON line, until SIGINT (first line: ``subscribed ...``).

A helper process of the multi-host test (test/ros/test_multihost.py): it runs inside a network
namespace that the test process cannot subscribe from. Each line is
``{"t": <wall time in s>, "level": <0 OK, 1 WARN, 2 ERROR>, "name": ..., "message": ..., "values": {...}}``.
"""
from __future__ import annotations

import json
import time


def main() -> None:
    """Subscribe to ``/diagnostics`` and print each status (flushed) until interrupted."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import ExternalShutdownException

    rclpy.init()
    node = rclpy.create_node("diagnostics_echo")

    def on_diagnostics(msg: DiagnosticArray) -> None:
        now = time.time()
        for st in msg.status:
            level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
            print(json.dumps({"t": now, "level": level, "name": st.name, "message": st.message,
                              "values": {kv.key: kv.value for kv in st.values}}), flush=True)

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
    print("subscribed to /diagnostics", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
