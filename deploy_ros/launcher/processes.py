"""Child processes of a run: each in its own process group, logged to a file, tied to its parent's
life (PR_SET_PDEATHSIG, SIGKILL, on Linux), started, killed and restarted by name, and listed in the
run's node table (<run dir>/PROCESS_TABLE), so that the soak, tests and flight software find a
node's pid, command and log without reading any log.

Stopping escalates: SIGINT to every group (rclpy nodes shut down cleanly on it), then SIGTERM, then
SIGKILL, so no child and no grandchild outlives `stop_all`. No ROS here.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import yaml

PROCESS_TABLE = "processes.yaml"
"""The node table of a run directory: one entry per process name, rewritten (atomically) on every start."""

TERMINATE_GRACE_S = 5.0
"""How long a child has to exit on SIGTERM before it gets SIGKILL (Child.stop)."""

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


def signal_group(pid: int, signum) -> None:
    """Send `signum` to the process group led by `pid` (every child here leads its own); gone is fine."""
    try:
        os.killpg(pid, signum)
    except (ProcessLookupError, PermissionError):
        pass


@dataclass(frozen=True)
class ProcessEntry:
    """One row of the node table."""

    name: str
    executable: str
    pid: int
    command: tuple[str, ...]
    log_path: Path
    started_at: str  # UTC, ISO 8601


def read_process_table(run_dir: Path) -> dict[str, ProcessEntry]:
    """The node table of `run_dir` by process name; empty before its first start."""
    try:
        document = yaml.safe_load((Path(run_dir) / PROCESS_TABLE).read_text(encoding="utf-8")) or {}
    except FileNotFoundError:
        return {}
    return {name: ProcessEntry(name, row["executable"], int(row["pid"]), tuple(row["command"]), Path(row["log"]),
                               row["started_at"]) for name, row in document.items()}


def write_process_table(run_dir: Path, entries: dict[str, ProcessEntry]) -> None:
    """Replace the node table of `run_dir` at once (a reader sees the old table or the new one)."""
    path = Path(run_dir) / PROCESS_TABLE
    document = {e.name: {"executable": e.executable, "pid": e.pid, "log": str(e.log_path),
                         "started_at": e.started_at, "command": list(e.command)} for e in entries.values()}
    scratch = path.with_name(f".{PROCESS_TABLE}.{os.getpid()}")
    scratch.write_text(yaml.safe_dump(document, sort_keys=False), encoding="utf-8")
    os.replace(scratch, path)


@dataclass
class Child:
    """A process in a process group of its own, stdout and stderr to `log_path`."""

    name: str
    command: list
    log_path: Path
    process: subprocess.Popen
    executable: str = ""
    started_at: str = ""
    reported_exit: bool = False

    @classmethod
    def start(cls, name: str, command: list, env: dict | None, log_path: Path, executable: str = "",
              cwd=None) -> Child:
        """Start `command` (log appended to). Call from the main thread: PR_SET_PDEATHSIG is per
        thread of the parent."""
        command = [str(part) for part in command]
        with open(log_path, "ab") as log:
            process = subprocess.Popen(command, env=env, cwd=cwd, stdin=subprocess.DEVNULL, stdout=log,
                                       stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=die_with_parent)
        return cls(name, command, Path(log_path), process, executable,
                   datetime.now(timezone.utc).isoformat(timespec="milliseconds"))

    @property
    def pid(self) -> int:
        return self.process.pid

    def poll(self):
        return self.process.poll()

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout)

    def output(self) -> str:
        """Everything the child wrote so far."""
        try:
            return self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def log_tail(self, lines: int = 15) -> str:
        return "\n".join(self.output().splitlines()[-lines:])

    def signal_group(self, signum) -> None:
        signal_group(self.process.pid, signum)

    def entry(self) -> ProcessEntry:
        return ProcessEntry(self.name, self.executable, self.pid, tuple(self.command), self.log_path, self.started_at)

    def stop(self, grace_s: float = TERMINATE_GRACE_S) -> int:
        """SIGTERM the process group, SIGKILL it after `grace_s`; the exit code."""
        stop_processes([self], ((signal.SIGTERM, grace_s), (signal.SIGKILL, 5.0)))
        return self.poll()


def stop_processes(children: list[Child], steps) -> None:
    """Send each signal of `steps` ((signal, wait_s), ...) to the groups of the children still
    running, waiting up to wait_s for them to exit; then SIGKILL every group, for grandchildren
    left in a group whose leader is gone."""
    running = list(children)
    for signum, wait_s in steps:
        running = [c for c in running if c.poll() is None]
        if not running:
            break
        for child in running:
            child.signal_group(signum)
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and any(c.poll() is None for c in running):
            time.sleep(0.02)
    for child in children:
        child.signal_group(signal.SIGKILL)
        try:
            child.process.wait(1.0)
        except subprocess.TimeoutExpired:
            pass


class ProcessGroup:
    """The children of one supervisor, by name, logged to log_dir/<log_prefix><name>.log. With a
    `table_dir` every start rewrites that run's node table: this group's children over the
    entries already there (another supervisor's nodes of the same run are kept). Call `start`
    and `restart` from the main thread (PR_SET_PDEATHSIG is per thread of the parent)."""

    def __init__(self, log_dir: Path, env: dict, table_dir: Path | None = None, log_prefix: str = ""):
        self.log_dir = Path(log_dir)
        self.env = env
        self.table_dir = None if table_dir is None else Path(table_dir)
        self.log_prefix = log_prefix
        self.children: list[Child] = []

    def start(self, name: str, command: list, executable: str = "") -> Child:
        """Start process `name`; ValueError if this group's `name` still runs."""
        running = self.get(name)
        if running is not None and running.poll() is None:
            raise ValueError(f"process {name} is running already (pid {running.pid})")
        child = Child.start(name, command, self.env, self.log_dir / f"{self.log_prefix}{name}.log", executable)
        self.children = [c for c in self.children if c.name != name] + [child]
        if self.table_dir is not None:
            write_process_table(self.table_dir, {**read_process_table(self.table_dir),
                                                 **{c.name: c.entry() for c in self.children}})
        return child

    def get(self, name: str) -> Child | None:
        return next((c for c in self.children if c.name == name), None)

    def _entry(self, name: str) -> ProcessEntry:
        child = self.get(name)
        table = {} if self.table_dir is None else read_process_table(self.table_dir)
        if child is None and name not in table:
            raise KeyError(f"no process {name} in this group or its node table")
        return child.entry() if child is not None else table[name]

    def kill(self, name: str, signum=signal.SIGKILL) -> None:
        """Signal the process group of `name`: this group's child, or the node table's entry."""
        signal_group(self._entry(name).pid, signum)

    def restart(self, name: str) -> Child:
        """Start `name` again with the command and executable it last ran with (this group's child,
        or the node table's entry), after stopping it if this group's child still runs."""
        entry = self._entry(name)
        running = self.get(name)
        if running is not None:
            running.stop()
        return self.start(name, list(entry.command), entry.executable)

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
        stop_processes(self.children, ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 5.0)))
        return {c.name: c.poll() for c in self.children}
