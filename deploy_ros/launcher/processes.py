"""Child processes of the launcher: started in their own process groups, logged to files, tied
to the launcher's life (PR_SET_PDEATHSIG, SIGKILL, on Linux) and stopped in order, SIGINT first.

Stopping sends SIGINT to every group (rclpy nodes shut down cleanly on it), waits, then SIGTERM,
then SIGKILL, so no child and no grandchild outlives `stop_all`. No ROS here.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

_PR_SET_PDEATHSIG = 1
try:
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _prctl = None


def die_with_parent():
    """preexec_fn: the child is killed (SIGKILL) when its parent dies, so none is orphaned.

    Not SIGTERM: a node wedged in its shutdown outlives that (seen: a Fast DDS 2.14 deadlock
    between its event thread and a discovery thread left a monitor running for good after its
    launcher was gone). The orderly stop is stop_all's; a parent that died had none, and every
    node's durable state (journal, state files) is fsync'd, so an abrupt end loses nothing.
    """
    # Between fork and exec in the child: no imports, no locks.
    if _prctl is not None:
        _prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


@dataclass
class Child:
    name: str
    command: list
    log_path: Path
    process: subprocess.Popen
    reported_exit: bool = False

    @property
    def pid(self) -> int:
        return self.process.pid

    def poll(self):
        return self.process.poll()

    def log_tail(self, lines: int = 15) -> str:
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def signal_group(self, signum) -> None:
        try:
            os.killpg(self.process.pid, signum)
        except (ProcessLookupError, PermissionError):
            pass


class ProcessGroup:
    """The launcher's children. Call `start` from the main thread (PR_SET_PDEATHSIG is per
    thread of the parent)."""

    def __init__(self, log_dir: Path):
        self.log_dir = Path(log_dir)
        self.children: list[Child] = []

    def start(self, name: str, command: list, env: dict) -> Child:
        log_path = self.log_dir / f"{name}.log"
        with open(log_path, "wb") as log:
            process = subprocess.Popen(
                [str(part) for part in command], env=env, stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=die_with_parent)
        child = Child(name, list(command), log_path, process)
        self.children.append(child)
        return child

    def get(self, name: str) -> Child | None:
        return next((c for c in self.children if c.name == name), None)

    def newly_exited(self) -> list[Child]:
        """Children that exited since the last call."""
        out = []
        for child in self.children:
            if not child.reported_exit and child.poll() is not None:
                child.reported_exit = True
                out.append(child)
        return out

    def stop_all(self, grace_s: float = 5.0) -> dict[str, int]:
        """SIGINT every group, then SIGTERM, then SIGKILL what is left; exit codes by name."""
        running = [c for c in self.children if c.poll() is None]
        for signum, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 5.0)):
            running = [c for c in running if c.poll() is None]
            if not running:
                break
            for child in running:
                child.signal_group(signum)
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline and any(c.poll() is None for c in running):
                time.sleep(0.02)
        for child in self.children:  # grandchildren left in a group whose leader is gone
            child.signal_group(signal.SIGKILL)
            try:
                child.process.wait(1.0)
            except subprocess.TimeoutExpired:
                pass
        return {c.name: c.poll() for c in self.children}
