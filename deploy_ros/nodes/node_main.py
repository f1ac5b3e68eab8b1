"""One main() for every node: init, spin, and a clean shutdown on SIGINT or SIGTERM."""
from __future__ import annotations

import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor

SPIN_TIMEOUT_S = 0.5
"""Longest one spin_once of the events executor waits before the loop looks at the context again."""


def spin(executor) -> None:
    """Spin `executor` (nodes added) until its context shuts down.

    The events executor (rclpy.experimental.EventsExecutor, rclpy 7.1) takes a message for about a
    third of what the single-threaded executor's wait set costs (docs/performance.md), but its own
    spin() takes a whole core and runs no callback: it is driven by spin_once with a timeout
    instead, which does run every callback (test/nodes/test_executor.py counts them). A context shut
    down by a signal wakes it at once (the executor registers its wake on the context)."""
    while executor.context.ok():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)


def run_node(node_class, args=None, executor_class=EventsExecutor) -> None:
    """Construct node_class() and spin it (on an executor_class(), default the events executor) until
    Ctrl-C or SIGTERM. A managed node waits UNCONFIGURED for its lifecycle manager
    (nodes/lifecycle_manager.py); an error at construction exits 2 with the reason; one inside a
    callback surfaces with its traceback.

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
    executor = executor_class()
    try:
        executor.add_node(node)
        spin(executor)
    except ExternalShutdownException:
        pass
    except RuntimeError:
        # A take cut short by the shutdown a signal started is that shutdown, not a fault.
        if rclpy.ok() and not signalled.is_set():
            raise
    finally:
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
