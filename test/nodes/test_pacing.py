"""PacedLoop: ticks on its own thread, stops cleanly, never bursts after a stall, surfaces errors."""
import threading
import time

import pytest

from deploy_ros.nodes.pacing import PacedLoop


def test_ticks_until_stopped_and_not_after(ros_node):
    ticks = []
    loop = PacedLoop(ros_node.node, 100.0, lambda: ticks.append(time.monotonic()))
    ros_node.spin_until(lambda: len(ticks) >= 10, 10, "ten ticks")
    loop.stop()
    count = len(ticks)
    time.sleep(0.1)
    assert len(ticks) == count
    assert all(b > a for a, b in zip(ticks, ticks[1:]))


def test_a_late_tick_is_not_made_up_with_a_burst(ros_node):
    period = 0.01
    ticks, stalled = [], threading.Event()

    def tick():
        ticks.append(time.monotonic())
        if len(ticks) == 5:
            time.sleep(0.3)  # thirty periods lost
            stalled.set()
    loop = PacedLoop(ros_node.node, 1 / period, tick)
    ros_node.spin_until(lambda: len(ticks) >= 15, 10, "ticks after the stall")
    loop.stop()
    resumed = ticks[4] + 0.3
    right_after = [t for t in ticks if resumed <= t < resumed + 5 * period]
    assert stalled.is_set() and len(right_after) <= 7  # a catch-up would fire ~30 at once


def test_an_error_in_a_tick_is_raised_in_the_executor_and_ends_the_loop(ros_node):
    calls = []

    def tick():
        calls.append(1)
        raise ZeroDivisionError("tick failed")
    loop = PacedLoop(ros_node.node, 200.0, tick)
    with pytest.raises(ZeroDivisionError, match="tick failed"):
        ros_node.spin_until(lambda: False, 10, "the error to surface")
    time.sleep(0.05)
    assert len(calls) == 1
    loop.stop()


def test_a_rate_must_be_positive(ros_node):
    with pytest.raises(ValueError, match="rate"):
        PacedLoop(ros_node.node, 0.0, lambda: None)
