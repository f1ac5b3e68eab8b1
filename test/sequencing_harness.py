"""Test helpers for the sequencer core: the default sequence, a core on a fresh journal, and an
ideal plant (actuators, coil, monitor) that answers commands at once, idempotently."""
from __future__ import annotations

import copy
import shutil
import tempfile
from collections import Counter
from pathlib import Path

import pytest
import yaml

from deploy_ros.model.messages import (
    AckResult, ActuatorAck, CoilAction, CoilCommand, CoilState, CoilStatus, DivergenceLevel,
    DivergenceReport, ReleaseAction, ReleaseCommand, SequencerState)
from deploy_ros.sequencing import Journal, SequencerCore, write_sequence

DEFAULT_SEQUENCE_FILE = Path(__file__).resolve().parent.parent / "config" / "sequence_default.yaml"


@pytest.fixture
def scratch(tmp_path):
    """A directory for journals: on tmpfs when there is one, where fsync costs nothing (the
    durability calls themselves are checked in test_journal), else tmp_path."""
    shm = Path("/dev/shm")
    if not shm.is_dir():
        yield tmp_path
        return
    directory = Path(tempfile.mkdtemp(dir=shm, prefix="deploy_ros_test_"))
    yield directory
    shutil.rmtree(directory, ignore_errors=True)


def default_mapping() -> dict:
    """A fresh copy of the `sequence` mapping of config/sequence_default.yaml."""
    return copy.deepcopy(yaml.safe_load(DEFAULT_SEQUENCE_FILE.read_text())["sequence"])


def make_sequence(tmp_path: Path, mapping: dict | None = None, name: str = "sequence.yaml"):
    """Write (with checksum) and return a sequence; the default one unless `mapping` is given."""
    return write_sequence(tmp_path / name, mapping if mapping is not None else default_mapping())


def make_core(tmp_path: Path, sequence=None, now: float = 0.0, journal_name: str = "journal.jsonl", **options):
    """A SequencerCore on the journal file `journal_name` in tmp_path (created or reopened)."""
    sequence = sequence if sequence is not None else make_sequence(tmp_path)
    journal = Journal.open(tmp_path / journal_name, sequence, now)
    return SequencerCore(sequence, journal, now, **options)


def crash(core_or_journal) -> None:
    """What a crash of the sequencer does to its journal, for an in-process restart: the records
    written stay, and the lock goes with the process (here: the journal is closed). A restart
    without it is refused, as a second sequencer would be."""
    journal = getattr(core_or_journal, "_journal", core_or_journal)
    journal.close()


def ok_report(now: float, step_index: int = 0, settled: bool = False, level=DivergenceLevel.OK):
    return DivergenceReport(stamp_s=now, level=int(level), step_index=step_index, step_settled=settled,
                            measurement_age_s=0.01, summary="")


def commands_of(outputs, action=None, kind=ReleaseCommand):
    """The commands of one kind (and action) in one or several Outputs."""
    outputs = outputs if isinstance(outputs, list) else [outputs]
    return [c for o in outputs for c in o.commands
            if isinstance(c, kind) and (action is None or c.action == action)]


def codes(outputs) -> list[str]:
    outputs = outputs if isinstance(outputs, list) else [outputs]
    return [str(e.code) for o in outputs for e in o.events]


class IdealPlant:
    """Hardware that does what it is told at once: hairpins release on ARM then FIRE (once;
    anything to a released hairpin answers ALREADY_RELEASED), the coil reaches its target, and
    the monitor reports a release step settled once its set is out."""

    def __init__(self, sequence, released=()):
        self.sequence = sequence
        self.released = set(released)
        self.releases = Counter()  # hairpins actually pulled, per actuator
        self.fires = Counter()  # FIRE commands received, per actuator
        self.armed: dict[str, int] = {}
        self.log: list = []  # every command received, in order

    def answer(self, command, now):
        """The inputs the core gets back for one command."""
        self.log.append(command)
        if isinstance(command, CoilCommand):
            state = {CoilAction.UNCOIL: CoilStatus.EXTENDED, CoilAction.TENSION_CORDS: CoilStatus.TENSIONED,
                     CoilAction.STOP: CoilStatus.STOPPED}.get(command.action, CoilStatus.IDLE)
            return [CoilState(stamp_s=now, state=int(state), last_command_id=command.command_id,
                              extension=1.0 if state == CoilStatus.EXTENDED else 0.0)]
        actuator = command.actuator_id
        if command.action == ReleaseAction.FIRE:
            self.fires[actuator] += 1
        if actuator in self.released:
            result = AckResult.ALREADY_RELEASED
        elif command.action == ReleaseAction.ARM:
            self.armed[actuator], result = command.arm_token, AckResult.ACCEPTED
        elif command.action == ReleaseAction.DISARM:
            self.armed.pop(actuator, None)
            result = AckResult.ACCEPTED
        elif self.armed.get(actuator) == command.arm_token:
            self.released.add(actuator)
            self.releases[actuator] += 1
            result = AckResult.RELEASED
        else:
            result = AckResult.REJECTED
        return [ActuatorAck(stamp_s=now, actuator_id=actuator, command_id=command.command_id,
                            action=int(command.action), result=int(result))]

    def report(self, core, now):
        """The monitor's report for the core's current step."""
        snap = core.snapshot(now)
        step = self.sequence.steps[snap.step_index]
        settled = step.kind == "release" and all(a in self.released for a in self.sequence.actuator_sets[step.set_id])
        return ok_report(now, snap.step_index, settled)


def feed(core, reply, now):
    """Give one plant reply to the core."""
    if isinstance(reply, ActuatorAck):
        return core.on_ack(reply, now)
    if isinstance(reply, CoilState):
        return core.on_coil_state(reply, now)
    return core.on_monitor(reply, now)


def deliver(core, plant, outputs, now) -> list:
    """Send the commands of `outputs` to the plant and its replies back, until quiet; every Outputs."""
    produced, queue = [outputs], list(outputs.commands)
    while queue:
        for reply in plant.answer(queue.pop(0), now):
            out = feed(core, reply, now)
            produced.append(out)
            queue += out.commands
    return produced


def run_to_end(core, plant, now=0.0, dt=0.1, limit=500, step_mode=False) -> tuple[list, float]:
    """Start (unless already running) and drive the core with the plant until it stops; all Outputs."""
    produced = deliver(core, plant, core.on_monitor(plant.report(core, now), now), now)
    if core.snapshot(now).state == SequencerState.READY:
        produced += deliver(core, plant, core.start(now, step_mode=step_mode), now)
    for _ in range(limit):
        state = core.snapshot(now).state
        if state in (SequencerState.COMPLETE, SequencerState.ABORTED, SequencerState.SAFE_HOLD):
            break
        now += dt
        if state == SequencerState.AWAITING_CONFIRM:
            produced += deliver(core, plant, core.confirm_step(core.snapshot(now).step_index, now), now)
        produced += deliver(core, plant, core.on_monitor(plant.report(core, now), now), now)
    return produced, now
