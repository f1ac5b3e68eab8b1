"""A fixed-rate loop on its own thread, for a node whose job is a fast stream."""
from __future__ import annotations

import threading
import time

from rclpy.clock import Clock, ClockType

ERROR_POLL_S = 0.5
"""How often the executor's thread looks for an error of the loop's thread."""


class PacedLoop:
    """Calls `tick()` at `rate_hz` on its own thread, on absolute deadlines of the steady clock.

    An rclpy timer at 200 Hz costs ~5 % of a core in the executor's wake-ups alone
    (docs/performance.md); this loop costs a sleep. The executor then spins only for the node's
    subscriptions. Steady deadlines do not drift and a wall-clock step does not move them; a
    tick that comes late is not made up (no burst after a stall). An exception in `tick` stops
    the loop and is raised in the executor's thread within ERROR_POLL_S (by the `watchdog`
    timer, on the steady clock: the events executor takes no guard condition, and calling into
    it from another thread crashes it), where it surfaces as one from a callback would; one
    during shutdown just ends the loop.
    """

    def __init__(self, node, rate_hz: float, tick):
        if not 0 < rate_hz <= 10_000:
            raise ValueError(f"rate must be in (0, 10000] Hz, got {rate_hz}")
        self._period_s = 1.0 / rate_hz
        self._tick = tick
        self._context = node.context
        self._stopping = threading.Event()
        self._error: BaseException | None = None
        self.watchdog = node.create_timer(ERROR_POLL_S, self._raise_error,  # the node's: destroyed by its owner
                                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._thread = threading.Thread(target=self._run, name=f"{node.get_name()}_paced_loop", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        deadline = time.monotonic()
        while not self._stopping.is_set():
            try:
                self._tick()
            except Exception as error:  # noqa: BLE001 - handed to the executor's thread
                if self._context.ok() and not self._stopping.is_set():
                    self._error = error
                return
            deadline += self._period_s
            now = time.monotonic()
            if deadline < now:
                deadline = now
            time.sleep(deadline - now)  # not Event.wait: 1.7 % of a core at 200 Hz against 2.5 %

    def _raise_error(self) -> None:
        if self._error is not None:
            raise self._error

    def stop(self, timeout_s: float = 2.0) -> None:
        """End the loop (within a period) and wait for its last tick to finish."""
        self._stopping.set()
        self._thread.join(timeout_s)
