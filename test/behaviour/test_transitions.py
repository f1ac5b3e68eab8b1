"""The sequencer's transition tables: the core keeps to them, the runs of the ideal plant take
every row of the state table and only rows of the step table, and docs/sequencer.md shows both
as they are (tools/draw_sequencer.py)."""
import importlib.util
import re
from pathlib import Path

import pytest

from deploy_ros.model.messages import (
    AckResult, ActuatorAck, CoilCommand, CoilState, CoilStatus, EventCode, ReleaseAction, ReleaseCommand,
    SequencerState, Stage)
from deploy_ros.sequencing import Journal, JournalError, LivenessPolicy, SequencerCore
from deploy_ros.sequencing.liveness import Heard
from deploy_ros.sequencing.transitions import (
    ALLOWED, STEP_ROWS, STEP_TRANSITIONS, TRANSITIONS, StepAwaits, TransitionError, step_transition, transition)
from sequencing_harness import IdealPlant, crash, deliver, make_core, make_sequence, run_to_end, scratch  # noqa: F401

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "sequencer.md"
NOTHING_SILENT = Heard({}, 2.0, {})

def recorded(monkeypatch, method: str, attribute: str) -> set:
    """Every (source, trigger, target) the cores change `attribute` along, by `method`, while the test runs."""
    seen = set()
    keep = getattr(SequencerCore, method)

    def recording(core, trigger, target):
        source = getattr(core, attribute)
        keep(core, trigger, target)
        seen.add((source, trigger, target))
    monkeypatch.setattr(SequencerCore, method, recording)
    return seen


@pytest.fixture
def taken(monkeypatch) -> set:
    """Every (state, trigger, next state) any core takes while the test runs."""
    return recorded(monkeypatch, "_transition", "_state")


@pytest.fixture
def steps_taken(monkeypatch) -> set:
    """Every (awaited, trigger, next awaited) any core's step takes while the test runs."""
    return recorded(monkeypatch, "_await", "_awaits")


def withholding(plant, action: ReleaseAction, withheld: list):
    """The plant's answer, except that release commands of `action` go to `withheld` unanswered."""
    answer = plant.answer

    def answering(command, now):
        if isinstance(command, ReleaseCommand) and command.action == action:
            withheld.append(command)
            return []
        return answer(command, now)
    return answering


def unanswered_coil(plant):
    """The plant's answer, except that coil commands go unanswered."""
    answer = plant.answer
    return lambda command, now: [] if isinstance(command, CoilCommand) else answer(command, now)


def plant_fired(plant) -> list:
    return [c for c in plant.log if isinstance(c, ReleaseCommand) and c.action == ReleaseAction.FIRE]


def started(core, plant, now=0.0, step_mode=False) -> list:
    """A monitor report, then start: every Outputs."""
    produced = deliver(core, plant, core.on_monitor(plant.report(core, now), now), now)
    return produced + deliver(core, plant, core.start(now, step_mode=step_mode), now)


def test_the_runs_of_the_ideal_plant_take_every_row_of_the_table(scratch, taken, steps_taken, monkeypatch):
    sequence = make_sequence(scratch)
    # A normal run, and its journal opened again: complete.
    core = make_core(scratch, sequence, journal_name="normal.jsonl")
    run_to_end(core, IdealPlant(sequence))
    assert core.snapshot(10.0).state is SequencerState.COMPLETE
    crash(core)
    assert make_core(scratch, sequence, journal_name="normal.jsonl").snapshot(0.0).state is SequencerState.COMPLETE

    # Hold and resume while running, then on to the end.
    core, plant = make_core(scratch, sequence, journal_name="hold.jsonl"), IdealPlant(sequence)
    started(core, plant)
    assert core.hold("pause", 0.1).accepted
    assert deliver(core, plant, core.resume(0.2), 0.2)[0].accepted
    run_to_end(core, plant, now=0.2)
    assert core.snapshot(10.0).state is SequencerState.COMPLETE

    # Step mode, held and resumed while awaiting confirmation, then confirmed step by step.
    core, plant = make_core(scratch, sequence, journal_name="step.jsonl"), IdealPlant(sequence)
    started(core, plant, step_mode=True)
    assert core.hold("look", 0.1).accepted and core.resume(0.2).accepted
    assert core.snapshot(0.2).state is SequencerState.AWAITING_CONFIRM
    run_to_end(core, plant, now=0.2, step_mode=True)
    assert core.snapshot(10.0).state is SequencerState.COMPLETE

    # Aborts: before the start, running, awaiting confirmation, held.
    for name, step_mode, hold in (("ready", None, False), ("running", False, False), ("confirm", True, False),
                                  ("held", False, True)):
        core, plant = make_core(scratch, sequence, journal_name=f"abort-{name}.jsonl"), IdealPlant(sequence)
        if step_mode is not None:
            started(core, plant, step_mode=step_mode)
        if hold:
            assert core.hold("pause", 0.1).accepted
        assert core.abort("stop", 0.2).accepted and core.snapshot(0.2).state is SequencerState.ABORTED

    # A FIRE with no acknowledgement, then a restart: SAFE_HOLD, resumed once and aborted once.
    for name, decide in (("resumed", lambda core: core.resume(1.0)), ("given-up", lambda core: core.abort("no", 1.0))):
        core, plant = make_core(scratch, sequence, journal_name=f"unacked-{name}.jsonl"), IdealPlant(sequence)
        plant.answer = withholding(plant, ReleaseAction.FIRE, [])
        started(core, plant)
        assert core.snapshot(0.0).step_id == "release_set1"  # its FIREs went out, unanswered
        crash(core)
        core = make_core(scratch, sequence, now=1.0, journal_name=f"unacked-{name}.jsonl")
        assert core.snapshot(1.0).state is SequencerState.SAFE_HOLD
        assert decide(core).accepted

    # Lost liveness: the monitor silent, running and awaiting confirmation; both holds end by
    # themselves once it is heard again, and a step held so for too long is aborted.
    for name, step_mode in (("running", False), ("confirm", True)):
        core, plant = make_core(scratch, sequence, journal_name=f"liveness-{name}.jsonl"), IdealPlant(sequence)
        started(core, plant, step_mode=step_mode)
        core.on_liveness(NOTHING_SILENT, 1.1)  # no report for 1.1 s
        assert core.snapshot(1.1).state is SequencerState.HOLD
        for now in (1.2, 1.8, 2.3):
            core.on_monitor(plant.report(core, now), now)
            core.on_liveness(NOTHING_SILENT, now)
        assert core.snapshot(2.3).state is (SequencerState.AWAITING_CONFIRM if step_mode else SequencerState.RUNNING)
    core, plant = make_core(scratch, sequence, journal_name="liveness-timeout.jsonl", liveness=LivenessPolicy(
        hold_timeout_s=2.0)), IdealPlant(sequence)
    started(core, plant)
    core.on_liveness(NOTHING_SILENT, 1.1)
    core.on_liveness(NOTHING_SILENT, 3.2)
    assert core.snapshot(3.2).state is SequencerState.ABORTED

    # Set 1 out but not settled, then a restart: the step has nothing to arm (in step mode, once confirmed).
    for step_mode in (False, True):
        journal = f"restart-released-{step_mode}.jsonl"
        core, plant = make_core(scratch, sequence, journal_name=journal), IdealPlant(sequence)
        started(core, plant)
        assert core.snapshot(0.0).released_sets == ("set1",) and core.snapshot(0.0).step_id == "release_set1"
        crash(core)
        core = make_core(scratch, sequence, now=1.0, journal_name=journal)
        started(core, plant, now=1.0, step_mode=step_mode)
        if step_mode:
            assert deliver(core, plant, core.confirm_step(1, 1.1), 1.1)[0].accepted
        assert [c.actuator_id for c in plant_fired(plant)].count("set1_arm0") == 1  # never armed again

    # A hold while ARMing whose DISARMs come back ALREADY_RELEASED: on resume, nothing to arm.
    core, plant = make_core(scratch, sequence, journal_name="released-while-held.jsonl"), IdealPlant(sequence)
    plant.answer = withholding(plant, ReleaseAction.ARM, [])
    started(core, plant)
    disarms = [c for c in core.hold("pause", 0.1).commands if c.action == ReleaseAction.DISARM]
    for disarm in disarms:
        assert core.on_ack(ActuatorAck(0.15, disarm.actuator_id, disarm.command_id, int(ReleaseAction.DISARM),
                                       int(AckResult.ALREADY_RELEASED)), 0.15).accepted
    resumed = core.resume(0.2)
    assert resumed.accepted and not [c for c in resumed.commands if c.action == ReleaseAction.ARM]
    assert core.snapshot(0.2).stage is Stage.SETTLING

    # Unanswered ARMs, FIREs and a coil command, aborted (the FIREs held first: still awaited).
    for name, action in (("arm", ReleaseAction.ARM), ("fire", ReleaseAction.FIRE), ("coil", None)):
        core, plant = make_core(scratch, sequence, journal_name=f"unanswered-{name}.jsonl"), IdealPlant(sequence)
        plant.answer = withholding(plant, action, []) if action is not None else unanswered_coil(plant)
        started(core, plant)
        if action is ReleaseAction.FIRE:
            assert core.hold("pause", 0.1).accepted
        assert core.abort("stop", 0.2).accepted

    # The coil held before it took its command, resumed, held again while turning.
    core, plant = make_core(scratch, sequence, journal_name="coil-held.jsonl"), IdealPlant(sequence)
    plant.answer = unanswered_coil(plant)
    started(core, plant)
    assert core.hold("pause", 0.1).accepted
    uncoil = [c for c in core.resume(0.2).commands if isinstance(c, CoilCommand)][-1]
    assert core.on_coil_state(CoilState(0.25, int(CoilStatus.UNCOILING), last_command_id=uncoil.command_id),
                              0.25).accepted
    assert core.hold("pause", 0.3).accepted and core.snapshot(0.3).stage is Stage.NONE

    # No monitor report when a release step begins (the interlock), also once confirmed; then aborted.
    for step_mode in (False, True):
        core, plant = make_core(scratch, sequence, journal_name=f"interlock-{step_mode}.jsonl"), IdealPlant(sequence)
        deliver(core, plant, core.start(0.0, step_mode=step_mode), 0.0)
        if step_mode:
            deliver(core, plant, core.confirm_step(0, 0.0), 0.0)
            assert core.confirm_step(1, 0.1).accepted
        assert core.snapshot(0.1).reason == "not arming set1: no monitor report received"
        assert core.abort("stop", 0.2).accepted

    # Every ARM answered ALREADY_RELEASED: nothing to fire.
    core, plant = make_core(scratch, sequence, journal_name="nothing-to-fire.jsonl"), IdealPlant(
        sequence, released=sequence.actuator_sets["set1"])
    started(core, plant)
    assert core.snapshot(0.0).released_sets == ("set1",) and not plant_fired(plant)

    # A hold while ARMing whose DISARMs are answered only after COMPLETE, when the journal fails:
    # the journal failure aborts a complete core.
    core, plant = make_core(scratch, sequence, journal_name="late.jsonl"), IdealPlant(sequence)
    answer, arms = plant.answer, []
    plant.answer = withholding(plant, ReleaseAction.ARM, arms)
    started(core, plant)
    held = core.hold("pause", 0.1)  # DISARMs what was armed: not delivered
    disarms = [c for c in held.commands if isinstance(c, ReleaseCommand) and c.action == ReleaseAction.DISARM]
    assert arms and len(disarms) == len(arms)
    plant.answer = answer
    deliver(core, plant, core.resume(0.2), 0.2)
    _, now = run_to_end(core, plant, now=0.2)
    assert core.snapshot(now).state is SequencerState.COMPLETE

    def disk_full(*args, **kwargs):
        raise JournalError("disk full")
    monkeypatch.setattr(Journal, "append", disk_full)
    late = core.on_ack(ActuatorAck(stamp_s=now, actuator_id=disarms[0].actuator_id, command_id=disarms[0].command_id,
                                   action=int(ReleaseAction.DISARM), result=int(AckResult.ALREADY_RELEASED)), now)
    assert "JOURNAL_FAILED" in [str(e.code) for e in late.events]
    assert core.snapshot(now).state is SequencerState.ABORTED

    assert taken <= ALLOWED
    assert taken == ALLOWED  # every row is taken by some run
    assert steps_taken <= set(STEP_ROWS)
    assert steps_taken == set(STEP_ROWS)  # and every row of the step table


def test_a_change_not_in_the_table_is_refused():
    assert transition(SequencerState.HOLD, "resume", SequencerState.RUNNING) is SequencerState.RUNNING
    with pytest.raises(TransitionError, match="no transition from ABORTED on 'resume' to RUNNING"):
        transition(SequencerState.ABORTED, "resume", SequencerState.RUNNING)
    with pytest.raises(TransitionError, match="from READY on 'hold'"):
        transition(SequencerState.READY, "hold", SequencerState.HOLD)


def test_the_core_refuses_a_change_not_in_the_table(scratch):
    core = make_core(scratch)
    with pytest.raises(TransitionError):
        core._transition("complete", SequencerState.COMPLETE)  # READY does not complete
    assert core.snapshot(0.0).state is SequencerState.READY


def test_a_step_change_not_in_the_table_is_refused(scratch):
    assert step_transition(StepAwaits.ARM_ACKS, "fire", StepAwaits.FIRE_ACKS).target is StepAwaits.FIRE_ACKS
    with pytest.raises(TransitionError, match="no step transition from FIRE_ACKS on 'arm' to ARM_ACKS"):
        step_transition(StepAwaits.FIRE_ACKS, "arm", StepAwaits.ARM_ACKS)  # a FIRE out is never re-armed
    core = make_core(scratch)
    with pytest.raises(TransitionError):
        core._await("fire", StepAwaits.FIRE_ACKS)  # nothing was armed
    assert core._awaits is StepAwaits.BEGIN and core._deadline is None


def test_every_state_is_in_the_tables_and_every_row_is_unique():
    assert {t.source for t in TRANSITIONS} | {t.target for t in TRANSITIONS} == set(SequencerState)
    assert len(ALLOWED) == len(TRANSITIONS)
    assert {t.source for t in STEP_TRANSITIONS} | {t.target for t in STEP_TRANSITIONS} == set(StepAwaits)
    assert len(STEP_ROWS) == len(STEP_TRANSITIONS)
    assert {t.source for t in STEP_TRANSITIONS if t.trigger == "abort"} == set(StepAwaits)  # abort from anywhere


def test_the_doc_shows_the_tables_as_they_are():
    spec = importlib.util.spec_from_file_location("draw_sequencer", ROOT / "tools" / "draw_sequencer.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    text = DOC.read_text()
    assert tool.redrawn(text) == text, "docs/sequencer.md differs from sequencing/transitions.py: run make drawings"
    assert len(re.findall(r"```mermaid\n", text)) == 2  # the states and the steps, nothing drawn by hand


def test_the_doc_describes_every_event():
    events = DOC.read_text().split("## Events", 1)[1]
    assert [code.name for code in EventCode if not re.search(rf"\b{code.name}\b", events)] == []
