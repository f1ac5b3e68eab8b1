"""One main() for every node: init, spin, and a clean shutdown on SIGINT or SIGTERM."""
from __future__ import annotations

import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException


def run_node(node_class, args=None, executor_class=None) -> None:
    """Construct node_class() and spin it (on an executor_class(), default a single thread) until Ctrl-C
    or SIGTERM. A managed node waits UNCONFIGURED for its lifecycle manager (nodes/lifecycle_manager.py);
    an error at construction exits 2 with the reason; one inside a callback surfaces with its traceback.

    Python-level handlers that only take note are installed before rclpy.init, whose own handlers
    (which end the spin) chain to them: Python's default SIGINT handler would otherwise raise
    KeyboardInterrupt at an arbitrary point, e.g. inside rclpy's message conversion.
    """
    signalled = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: signalled.set())
    rclpy.init(args=args)
    try:
        node = node_class()
    except (ValueError, OSError) as error:
        print(f"{node_class.__name__}: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    try:
        rclpy.spin(node, executor=executor_class() if executor_class else None)
    except ExternalShutdownException:
        pass
    except RuntimeError:
        # A take cut short by the shutdown a signal started is that shutdown, not a fault.
        if rclpy.ok() and not signalled.is_set():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
