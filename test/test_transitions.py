"""The sequencer's transition table: the core keeps to it, the runs of the ideal plant take every
row of it, and docs/sequencer.md shows it as it is."""
import re
from pathlib import Path

import pytest

from deploy_ros.model.messages import AckResult, ActuatorAck, EventCode, ReleaseAction, ReleaseCommand, SequencerState
from deploy_ros.sequencing import Journal, JournalError, LivenessPolicy, SequencerCore
from deploy_ros.sequencing.liveness import Heard
from deploy_ros.sequencing.transitions import (
    ALLOWED, TRANSITIONS, TransitionError, state_diagram, transition, transition_table)
from sequencing_harness import IdealPlant, crash, deliver, make_core, make_sequence, run_to_end, scratch  # noqa: F401

DOC = Path(__file__).resolve().parent.parent / "docs" / "sequencer.md"
NOTHING_SILENT = Heard({}, 2.0, {})

@pytest.fixture
def taken(monkeypatch) -> set:
    """Every (state, trigger, next state) any core takes while the test runs."""
    seen = set()
    keep = SequencerCore._transition

    def recording(core, trigger, target):
        source = core._state
        keep(core, trigger, target)
        seen.add((source, trigger, target))
    monkeypatch.setattr(SequencerCore, "_transition", recording)
    return seen


def withholding(plant, action: ReleaseAction, withheld: list):
    """The plant's answer, except that release commands of `action` go to `withheld` unanswered."""
    answer = plant.answer

    def answering(command, now):
        if isinstance(command, ReleaseCommand) and command.action == action:
            withheld.append(command)
            return []
        return answer(command, now)
    return answering


def started(core, plant, now=0.0, step_mode=False) -> list:
    """A monitor report, then start: every Outputs."""
    produced = deliver(core, plant, core.on_monitor(plant.report(core, now), now), now)
    return produced + deliver(core, plant, core.start(now, step_mode=step_mode), now)


def test_the_runs_of_the_ideal_plant_take_every_row_of_the_table(scratch, taken, monkeypatch):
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


def test_every_state_is_in_the_table_and_every_row_is_unique():
    assert {t.source for t in TRANSITIONS} | {t.target for t in TRANSITIONS} == set(SequencerState)
    assert len(ALLOWED) == len(TRANSITIONS)


def test_the_doc_shows_the_table_as_it_is():
    text = DOC.read_text()
    diagrams = re.findall(r"```mermaid\n(.*?)```", text, re.S)
    assert diagrams == [state_diagram()], "docs/sequencer.md: paste state_diagram() of sequencing/transitions.py"
    assert transition_table() in text, "docs/sequencer.md: paste transition_table() of sequencing/transitions.py"


def test_the_doc_describes_every_event():
    events = DOC.read_text().split("## Events", 1)[1]
    assert [code.name for code in EventCode if not re.search(rf"\b{code.name}\b", events)] == []
