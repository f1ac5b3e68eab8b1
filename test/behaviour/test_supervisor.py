"""The sequencer's supervisor with the ideal plant: silent actuators and coil, start gating, the
resume guard, a new core after an abort, and the end of a run (operator authority off; with it:
test_supervisor_requests)."""
from dataclasses import replace
from pathlib import Path

import pytest

from deploy_ros.kinematics.structure_file import module_from_parameters, structure_section
from deploy_ros.model import topics
from deploy_ros.model.messages import (
    ActuatorState, ActuatorStatus, CoilAction, CoilCommand, CoilState, CoilStatus, EventCode, OperatorCommandRequest,
    ReleaseAction, ReleaseCommand, RunDeploymentGoal, SequencerState, ValidateSequenceRequest)
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.sequencing import Journal, LivenessPolicy, ReactionPolicy, load_sequence
from deploy_ros.sequencing.journal import journal_name
from deploy_ros.sequencing.supervisor import TERMINAL, RunOutcome, SequencerSupervisor, SupervisorConfig
from sequencing_harness import DEFAULT_SEQUENCE_FILE, IdealPlant, codes, commands_of, deliver, scratch  # noqa: F401

PARAMS = structure_section(Path(__file__).resolve().parents[2] / "config" / "prototype_1p7m.yaml")
SET1 = ["set1_arm0", "set1_arm1", "set1_arm2", "set1_arm3"]
SET2 = ["set2_arm0", "set2_arm1", "set2_arm2", "set2_arm3"]
DT = 0.1


class Plant(IdealPlant):
    """The ideal plant whose actuators and coil mechanism also report their status periodically."""

    def __init__(self, sequence, released=()):
        super().__init__(sequence, released)
        self.coil = CoilState(stamp_s=-1.0, state=int(CoilStatus.IDLE))
        self.sent_at: list = []  # (when, command) of every command received

    def answer(self, command, now):
        self.sent_at.append((now, command))
        replies = super().answer(command, now)
        self.coil = next((reply for reply in replies if isinstance(reply, CoilState)), self.coil)
        return replies

    def heartbeat(self, supervisor, now, silent=()) -> list:
        """Every status report but those of `silent`, stamped half a tick ago; every Outputs."""
        stamp = now - DT / 2
        produced = [supervisor.on_status(ActuatorStatus(
            stamp, actuator, set_id, ActuatorState.RELEASED if actuator in self.released else ActuatorState.SAFE, 0),
            now) for set_id, members in self.sequence.actuator_sets.items() for actuator in members
            if actuator not in silent]
        if "coil_mechanism" not in silent:
            produced += deliver(supervisor, self, supervisor.on_coil_state(replace(self.coil, stamp_s=stamp), now),
                                now)
        assert all(outputs.accepted for outputs in produced), codes(produced)
        return produced


def new_supervisor(directory, **options) -> SequencerSupervisor:
    """A supervisor of the prototype structure with its journals in `directory`, nothing loaded."""
    return SequencerSupervisor(SupervisorConfig(
        module=module_from_parameters(PARAMS["structure"]), limits=PlanningLimits.from_parameters(PARAMS["planning"]),
        journal_dir=directory, **options))


def make_supervisor(directory, **options) -> SequencerSupervisor:
    """A supervisor with the default sequence loaded."""
    supervisor = new_supervisor(directory, **options)
    assert supervisor.load_file(str(DEFAULT_SEQUENCE_FILE), 0.0).accepted
    return supervisor


def drive(supervisor, plant, now, duration, silent=lambda now: (), settled_from=None) -> tuple[list, float]:
    """Run the node's loop for `duration` s (or until the core stops): status heartbeats (but
    those `silent(now)` names), a monitor report (not settled before `settled_from`) and the
    tick, each answered by the plant; every Reply."""
    produced, end = [], now + duration
    while now < end - 1e-9 and supervisor.state(now) not in TERMINAL:
        now += DT
        produced += plant.heartbeat(supervisor, now, silent(now))
        report = plant.report(supervisor, now)
        if settled_from is not None and now < settled_from:
            report = replace(report, step_settled=False)
        produced += deliver(supervisor, plant, supervisor.on_monitor(report, now), now)
        produced += deliver(supervisor, plant, supervisor.tick(now), now)
    return produced, now


def goal(now, sequence_checksum="") -> RunDeploymentGoal:
    return RunDeploymentGoal(sequence_checksum, False, now, 0)


def command(name, now, reason="") -> OperatorCommandRequest:
    return OperatorCommandRequest(name, reason, now, 0)


def start(supervisor, plant, now=0.0) -> tuple[list, float]:
    """Hear every node, then take a goal, which starts at once; every Reply."""
    produced, now = drive(supervisor, plant, now, DT)
    assert supervisor.preflight_problems(now) == []
    began = supervisor.begin_goal(goal(now), b"", now)
    assert began.accepted and supervisor.state(now) is SequencerState.RUNNING, began.message
    produced += deliver(supervisor, plant, began, now)
    return produced, now


def fired(plant) -> list[str]:
    """Every actuator the plant was sent a FIRE, in order."""
    return [c.actuator_id for c in plant.log if isinstance(c, ReleaseCommand) and c.action == ReleaseAction.FIRE]


def test_a_start_waits_for_every_node_to_be_heard(scratch):
    supervisor = make_supervisor(scratch)
    plant = Plant(supervisor.sequence)
    assert supervisor.preflight_problems(0.0, ["/deploy/coil_command"]) == [
        "actuators not reporting status: " + ", ".join(f"{a} (never reported)" for a in SET1 + SET2),
        "no coil mechanism state", "nothing subscribed to /deploy/coil_command yet", "no monitor report"]
    plant.heartbeat(supervisor, 1.0, silent={"set2_arm3"})
    assert supervisor.preflight_problems(1.0) == [
        "actuators not reporting status: set2_arm3 (never reported)", "no monitor report"]
    plant.heartbeat(supervisor, 1.1)
    assert supervisor.on_monitor(replace(plant.report(supervisor, 1.1), step_index=2), 1.1).accepted
    assert supervisor.preflight_problems(1.1) == [
        "the monitor judges step 2; the sequence begins at step 0"]  # a verdict about another step
    assert supervisor.on_monitor(plant.report(supervisor, 1.2), 1.2).accepted
    assert supervisor.preflight_problems(1.2) == []
    # Heard once is not enough: after the monitor timeout without a word, the coil and monitor are missing again.
    assert supervisor.preflight_problems(2.3) == ["no coil mechanism state", "no monitor report"]
    assert "(silent 2.2 s)" in supervisor.preflight_problems(3.3)[0]  # and the actuators after theirs


def test_an_actuator_silent_before_its_fire_aborts_when_so_configured_and_it_is_never_fired(scratch):
    supervisor = make_supervisor(scratch, policy=ReactionPolicy(actuator_lost="abort"))
    plant = Plant(supervisor.sequence)
    produced, now = start(supervisor, plant)
    # set2_arm0 goes silent at the start; set1 takes 5 s to settle.
    produced, now = drive(supervisor, plant, now, 10.0, silent=lambda now: {"set2_arm0"}, settled_from=now + 5.0)
    snapshot = supervisor.snapshot(now)
    assert snapshot.state is SequencerState.ABORTED and snapshot.released_sets == ("set1",)
    assert snapshot.reason.startswith("actuator status lost: set2_arm0 (silent 2.")
    assert snapshot.reason.endswith("(timeout 2 s)")
    assert codes(produced).count("ACK_TIMEOUT") == 1 and 2.0 < now < 2.5
    assert fired(plant) == SET1  # nothing of set2 was armed or fired
    assert not [c for c in commands_of(produced, ReleaseAction.ARM) if c.set_id == "set2"]


def test_an_actuator_silent_after_its_set_released_does_not_stop_the_run(scratch):
    supervisor = make_supervisor(scratch)
    plant = Plant(supervisor.sequence)
    _, now = start(supervisor, plant)
    def silent(now):  # set1_arm0 once its set is out, the coil during the release steps
        snapshot = supervisor.snapshot(now)
        return ({"set1_arm0"} if "set1" in snapshot.released_sets else set()) | (
            {"coil_mechanism"} if snapshot.step_kind == "release" else set())
    produced, now = drive(supervisor, plant, now, 20.0, silent=silent, settled_from=now + 6.0)
    snapshot = supervisor.snapshot(now)
    assert snapshot.state is SequencerState.COMPLETE, snapshot.reason
    assert now > 6.0 and "ACK_TIMEOUT" not in codes(produced)  # set1_arm0 was silent for over 5 s
    assert sorted(fired(plant)) == SET1 + SET2


def test_an_actuator_silent_before_its_fire_holds_and_the_run_goes_on_by_itself_once_it_is_heard_again(scratch):
    supervisor = make_supervisor(scratch)
    plant = Plant(supervisor.sequence)
    _, now = start(supervisor, plant)
    cut_off = (now + 1.0, now + 4.0)  # set2's actuators cut off for 3 s while set 1 settles
    produced, now = drive(supervisor, plant, now, 20.0, silent=lambda t: set(SET2) if cut_off[0] <= t < cut_off[1]
                          else set(), settled_from=now + 6.0)
    assert supervisor.state(now) is SequencerState.COMPLETE
    held = [e for e in (e for o in produced for e in o.events) if e.code is EventCode.HOLD]
    assert len(held) == 1 and held[0].detail.startswith("actuator status lost: set2_arm0 (silent 2.")
    resumed = [e for e in (e for o in produced for e in o.events) if e.code is EventCode.RESUMED]
    assert len(resumed) == 1 and resumed[0].detail.startswith("resumed by itself") and resumed[0].stamp_s >= cut_off[1] + 1.0
    set2_commands = [t for t, c in plant.sent_at if isinstance(c, ReleaseCommand) and c.set_id == "set2"]
    assert min(set2_commands) > resumed[0].stamp_s - 1e-9  # nothing of set 2 before the hold ended
    assert fired(plant) == SET1 + SET2 and max(plant.releases.values()) == 1


def test_a_hold_for_a_silent_actuator_longer_than_the_liveness_hold_timeout_aborts_saying_why(scratch):
    supervisor = make_supervisor(scratch, liveness=LivenessPolicy(hold_timeout_s=4.0))
    plant = Plant(supervisor.sequence)
    _, now = start(supervisor, plant)
    _, now = drive(supervisor, plant, now, 10.0, silent=lambda now: {"set2_arm1"}, settled_from=now + 5.0)
    snapshot = supervisor.snapshot(now)
    assert snapshot.state is SequencerState.ABORTED, snapshot.reason
    assert snapshot.reason.startswith("held 4.1 s in step 1 'release_set1' for lost liveness, longer than "
                                      "liveness_hold_timeout_s = 4 s: actuator status lost: set2_arm1 (silent 6.")
    assert fired(plant) == SET1


def test_the_coil_mechanism_silent_during_a_coil_step_holds(scratch):
    supervisor = make_supervisor(scratch)
    plant = Plant(supervisor.sequence)
    answer = plant.answer

    def turning(command, now):  # the drum takes the UNCOIL command and keeps turning
        replies = [replace(reply, state=int(CoilStatus.UNCOILING)) if isinstance(reply, CoilState) else reply
                   for reply in answer(command, now)]
        plant.coil = next((reply for reply in replies if isinstance(reply, CoilState)), plant.coil)
        return replies
    plant.answer = turning
    _, now = start(supervisor, plant)
    produced, now = drive(supervisor, plant, now, 1.0)
    assert supervisor.snapshot(now).step_id == "uncoil" and "ACK_TIMEOUT" not in codes(produced)
    produced, now = drive(supervisor, plant, now, 3.0, silent=lambda now: {"coil_mechanism"})
    snapshot = supervisor.snapshot(now)
    assert snapshot.state is SequencerState.HOLD and snapshot.reason.startswith(
        "actuator status lost: coil_mechanism (silent 2.")
    assert [c.action for c in commands_of(produced, kind=CoilCommand)] == [CoilAction.STOP]


def test_resume_is_refused_while_an_actuator_is_silent_and_allowed_once_it_reports(scratch):
    supervisor = make_supervisor(scratch, liveness=LivenessPolicy(resume_after_s=0.0))  # the operator resumes
    plant = Plant(supervisor.sequence)
    _, now = start(supervisor, plant)
    _, now = drive(supervisor, plant, now, 3.0, silent=lambda now: {"set2_arm1"}, settled_from=now + 10.0)
    snapshot = supervisor.snapshot(now)
    assert snapshot.state is SequencerState.HOLD and snapshot.reason.startswith(
        "actuator status lost: set2_arm1")
    refused = supervisor.resume(command("resume", now), b"", now)
    assert not refused.accepted and refused.message.startswith("cannot resume: actuator status lost: set2_arm1 (silent")
    assert codes(refused) == ["INPUT_REJECTED"] and supervisor.state(now) is SequencerState.HOLD
    _, now = drive(supervisor, plant, now, 3.0, silent=lambda now: {"set2_arm1"})  # still silent: held, once
    assert supervisor.state(now) is SequencerState.HOLD
    _, now = drive(supervisor, plant, now, DT)  # it reports again
    resumed = deliver(supervisor, plant, supervisor.resume(command("resume", now), b"", now), now)
    assert resumed[0].accepted and "RESUMED" in codes(resumed)
    _, now = drive(supervisor, plant, now, 20.0)
    assert supervisor.state(now) is SequencerState.COMPLETE
    assert sorted(fired(plant)) == SET1 + SET2 and max(plant.releases.values()) == 1


def test_a_new_core_after_an_abort_never_fires_again_what_the_journal_shows_fired(scratch):
    supervisor = make_supervisor(scratch)
    plant = Plant(supervisor.sequence)
    _, now = start(supervisor, plant)
    _, now = drive(supervisor, plant, now, 1.0, settled_from=now + 10.0)  # set1 out, not settled
    stopped = supervisor.abort(command("abort", now, "stop"), b"", now)
    assert [e.detail for e in stopped.events if e.code is EventCode.ABORTED] == [
        "operator: stop (requested by a caller (operator authentication off))"]
    aborted = supervisor.core
    assert stopped.outcome == RunOutcome(False, SequencerState.ABORTED, 1, ("set1",), "operator: stop")
    began = supervisor.begin_goal(goal(now), b"", now)
    assert began.accepted and began.state_changed and supervisor.core is not aborted
    assert "JOURNAL_RESTORED" in codes(began)
    assert supervisor.journal.path == scratch / journal_name(supervisor.sequence)  # the same journal
    assert supervisor.preflight_problems(now) == ["no monitor report received"]  # by the new core
    assert supervisor.state(now) is SequencerState.READY  # the new core waits to hear the monitor
    produced = deliver(supervisor, plant, began, now)
    produced += drive(supervisor, plant, now, 20.0)[0]  # started by the ticks
    assert supervisor.state(now + 20.0) is SequencerState.COMPLETE
    assert fired(plant) == SET1 + SET2  # set1 once, before the abort
    assert not [c for c in commands_of(produced) if c.set_id == "set1" and c.action != ReleaseAction.DISARM]


def test_a_new_core_after_an_abort_with_a_fire_unacknowledged_waits_in_safe_hold(scratch):
    supervisor = make_supervisor(scratch)
    plant = Plant(supervisor.sequence)
    _, now = start(supervisor, plant)
    _, now = drive(supervisor, plant, now, DT, settled_from=now + 10.0)  # set1 released
    assert supervisor.snapshot(now).released_sets == ("set1",)
    answer = plant.answer  # set2's FIREs go out, their acks are lost

    def losing_fire_acks(command, now):
        return [] if isinstance(command, ReleaseCommand) and command.action == ReleaseAction.FIRE else answer(command, now)
    plant.answer = losing_fire_acks
    now += DT
    produced = deliver(supervisor, plant, supervisor.on_monitor(
        replace(plant.report(supervisor, now), step_settled=True), now), now)
    assert [c.actuator_id for c in commands_of(produced, ReleaseAction.FIRE)] == SET2
    assert supervisor.abort(command("abort", now, "lost acks"), b"", now).outcome is not None
    prepared = supervisor.begin_goal(goal(now), b"", now)
    assert not prepared.accepted and prepared.message.startswith(
        "cannot start in state SAFE_HOLD: the journal shows FIRE with no acknowledgement of release: set2_arm0")
    assert "SAFE_HOLD" in codes(prepared) and prepared.outcome.final_state is SequencerState.SAFE_HOLD
    assert supervisor.core.fired("set2_arm0") and supervisor.core.fired("set1_arm0")


def test_the_run_ends_once_with_its_outcome(scratch):
    supervisor = make_supervisor(scratch)
    plant = Plant(supervisor.sequence)
    assert not supervisor.busy(0.0)
    produced, now = start(supervisor, plant)
    second = supervisor.begin_goal(goal(now), b"", now)
    assert not second.accepted and second.message == "a deployment is already running (one goal at a time)"
    assert second.outcome.final_state is SequencerState.RUNNING  # the refused goal's result
    assert supervisor.busy(now) and supervisor.state(now) is SequencerState.RUNNING
    loading = supervisor.validate(ValidateSequenceRequest(DEFAULT_SEQUENCE_FILE.read_text(), True, now, 0), b"", now)
    assert not loading.accepted and loading.sequence is not None
    assert loading.errors == ("valid, not loaded: a deployment is running",)
    more, now = drive(supervisor, plant, now, 20.0)
    outcomes = [reply.outcome for reply in produced + more if reply.outcome is not None]
    assert outcomes == [RunOutcome(True, SequencerState.COMPLETE, 4, ("set1", "set2"), "")]  # once
    assert supervisor.tick(now).outcome is None
    assert not supervisor.busy(now)
    core = supervisor.core
    checked = supervisor.validate(ValidateSequenceRequest("", False, now, 0), b"", now)  # the loaded one
    assert checked.accepted and checked.sequence is supervisor.sequence and checked.errors == ()
    reloaded = supervisor.validate(ValidateSequenceRequest("", True, now, 0), b"", now)
    assert reloaded.accepted and not reloaded.state_changed and supervisor.core is core  # the same: no new core
    refused = supervisor.validate(ValidateSequenceRequest("sequence: {}", True, now, 0), b"", now)
    assert refused.errors and refused.sequence is None and supervisor.core is core  # refused contents change nothing
    refused = supervisor.begin_goal(goal(now), b"", now)
    assert not refused.accepted and refused.message.startswith(
        "sequence 'sspp-1p7m-3sq-2step' is already complete (journal")
    other = supervisor.begin_goal(goal(now, "sha256:0"), b"", now)
    assert not other.accepted and other.message.startswith("the goal names sequence sha256:0, but the loaded one is")


def test_a_cancel_aborts_a_run_not_ended(scratch):
    supervisor = make_supervisor(scratch)
    plant = Plant(supervisor.sequence)
    _, now = start(supervisor, plant)
    outputs = supervisor.cancel_goal(now)
    assert [e.detail for e in outputs.events if e.code is EventCode.ABORTED] == [
        "operator: run_deployment goal cancelled (requested by a cancel of the goal (anyone's, not authenticated))"]
    assert outputs.outcome.final_state is SequencerState.ABORTED
    assert supervisor.cancel_goal(now).events == ()  # already ended


def test_requests_without_a_sequence_are_refused_with_why(scratch):
    supervisor = new_supervisor(scratch, known_actuators=("set1_arm0",))
    refused = supervisor.load_file(str(DEFAULT_SEQUENCE_FILE), 0.0)
    assert not refused.accepted and "set2_arm0" in refused.message and codes(refused) == ["INPUT_REJECTED"]
    assert supervisor.state(0.0) is SequencerState.IDLE and supervisor.refusal.startswith("sequence ")
    for outputs, service in ((supervisor.resume(command("resume", 0.0), b"", 0.0), topics.RESUME),
                             (supervisor.hold(command("hold", 0.0, "x"), b"", 0.0), topics.HOLD)):
        assert not outputs.accepted and outputs.events == () and supervisor.refusal in outputs.message
        assert outputs.rejections == ((service.name, outputs.message),)  # a rejection, not a sequencer event
    began = supervisor.begin_goal(goal(0.0), b"", 0.0)
    assert not began.accepted and began.message == supervisor.refusal
    assert began.outcome == RunOutcome(False, SequencerState.IDLE, 0, (), supervisor.refusal)
    assert supervisor.outcome(0.0, "why") == RunOutcome(False, SequencerState.IDLE, 0, (), "why")


def test_a_journal_held_by_another_sequencer_is_a_bad_configuration_at_start_only(scratch):
    sequence = load_sequence(DEFAULT_SEQUENCE_FILE)
    held = Journal.open(scratch / journal_name(sequence), sequence, 0.0)  # another sequencer's
    with pytest.raises(ValueError, match="held by|in use|lock"):
        new_supervisor(scratch).load_file(str(DEFAULT_SEQUENCE_FILE), 0.0, at_start=True)
    refused = new_supervisor(scratch).load_file(str(DEFAULT_SEQUENCE_FILE), 0.0)
    assert not refused.accepted and codes(refused) == ["INPUT_REJECTED"]
    held.close()
    assert new_supervisor(scratch).load_file(str(DEFAULT_SEQUENCE_FILE), 0.0).accepted


def test_an_actuator_lost_reaction_must_hold_or_abort():
    with pytest.raises(ValueError, match="actuator_lost must be hold or abort"):
        ReactionPolicy(actuator_lost="continue")
