"""The sequencer's requests, pure: operator authority (who may ask what, when a request's counter
is recorded) and the goal protocol (a goal waits for every node, starts from the tick or is
refused at start_timeout_s, and a cancel before its start refuses it)."""
from dataclasses import replace

from deploy_ros.model import topics
from deploy_ros.model.messages import (
    ConfirmStepRequest, EventCode, OperatorCommandRequest, RunDeploymentGoal, SequencerState, ValidateSequenceRequest)
from deploy_ros.security.keys import OPERATOR, derive_private_key
from deploy_ros.security.operator import sign_request
from sequencing_harness import DEFAULT_SEQUENCE_FILE, codes, deliver, scratch  # noqa: F401
from test_supervisor import DT, Plant, drive, make_supervisor

OPERATOR_KEY = derive_private_key(bytes(range(32)), OPERATOR)


def signed(request) -> tuple:
    """The request and the operator's signature of it: what the node hands the supervisor."""
    return request, sign_request(OPERATOR_KEY, request)


def guarded(directory, **options):
    """A supervisor with the default sequence loaded that takes the operator's word only, and its plant."""
    supervisor = make_supervisor(directory, operator_key=OPERATOR_KEY.public_key(), **options)
    return supervisor, Plant(supervisor.sequence)


def rejected(reply) -> list[str]:
    return [interface for interface, _ in reply.rejections]


def test_nothing_goes_ahead_without_the_operators_signature_but_anyone_may_hold_and_abort(scratch):
    supervisor, plant = guarded(scratch)
    _, now = drive(supervisor, plant, 0.0, DT)
    goal = supervisor.begin_goal(RunDeploymentGoal("", False, now, 1), b"", now)
    assert not goal.accepted and goal.message.startswith("cannot start a deployment: unauthenticated")
    assert rejected(goal) == [topics.RUN_DEPLOYMENT.name] and goal.outcome.final_state is SequencerState.READY
    text = DEFAULT_SEQUENCE_FILE.read_text()
    load = supervisor.validate(ValidateSequenceRequest(text, True, now, 1), b"", now)
    assert not load.accepted and load.errors[0].startswith("cannot load a sequence: unauthenticated")
    assert load.sequence is None and rejected(load) == [topics.VALIDATE.name]
    check = supervisor.validate(ValidateSequenceRequest(text, False, now, 1), b"", now)
    assert check.accepted and check.sequence.checksum == supervisor.sequence.checksum  # anyone may check
    forged = replace(ValidateSequenceRequest(text, True, now, 2), load=False)
    assert "authentication failed" in supervisor.validate(
        replace(forged, load=True), sign_request(OPERATOR_KEY, forged), now).errors[0]
    for reply, service in ((supervisor.resume(OperatorCommandRequest("resume", "", now, 1), b"", now), topics.RESUME),
                           (supervisor.confirm_step(ConfirmStepRequest(0, now, 1), b"", now), topics.CONFIRM_STEP)):
        assert not reply.accepted and "unauthenticated" in reply.message and rejected(reply) == [service.name]
    assert supervisor.state(now) is SequencerState.READY

    began = supervisor.begin_goal(*signed(RunDeploymentGoal("", False, now, 3)), now)
    assert began.accepted and supervisor.state(now) is SequencerState.RUNNING
    held = supervisor.hold(OperatorCommandRequest("hold", "anyone", now, 0), b"", now)
    assert held.accepted and held.message == "hold done"
    assert [e.detail for e in held.events if e.code is EventCode.HOLD] == [
        "operator: anyone (requested by a caller not authenticated (unauthenticated: auth_tag is empty and the "
        "operator's signature is required))"]
    resumed = supervisor.resume(*signed(OperatorCommandRequest("resume", "", now, 4)), now)
    assert resumed.accepted and resumed.message == "resume done"
    aborted = supervisor.abort(*signed(OperatorCommandRequest("abort", "done", now, 5)), now)
    assert [e.detail for e in aborted.events if e.code is EventCode.ABORTED] == [
        "operator: done (requested by the operator, authenticated)"]
    assert aborted.outcome.final_state is SequencerState.ABORTED


def test_a_requests_counter_is_recorded_once_it_has_been_acted_on(scratch):
    supervisor, plant = guarded(scratch)
    _, now = drive(supervisor, plant, 0.0, DT)
    resume = signed(OperatorCommandRequest("resume", "", now, 10))
    early = supervisor.resume(*resume, now)  # refused for the state: its counter is not used up
    assert not early.accepted and early.message == "cannot resume in state READY"
    goal = signed(RunDeploymentGoal("", False, now, 11))
    assert supervisor.begin_goal(*goal, now).accepted  # a counter above the refused resume's
    again = supervisor.begin_goal(*goal, now)
    assert not again.accepted and again.message == "a deployment is already running (one goal at a time)"
    assert supervisor.hold(OperatorCommandRequest("hold", "", now, 0), b"", now).accepted
    replayed = supervisor.resume(*resume, now)
    assert not replayed.accepted and "replayed or out of order: auth_counter 10 is not after the last accepted 11" \
        in replayed.message
    assert supervisor.resume(*signed(OperatorCommandRequest("resume", "", now, 12)), now).accepted
    copy = supervisor.resume(*signed(OperatorCommandRequest("resume", "", now, 12)), now)
    assert "replayed or out of order" in copy.message
    stop = signed(OperatorCommandRequest("abort", "", now, 13))
    assert supervisor.abort(*stop, now).accepted
    assert supervisor.begin_goal(*signed(RunDeploymentGoal("", False, now, 13)), now).message.startswith(
        "cannot start a deployment: replayed or out of order")  # the abort's counter was recorded


def test_a_goal_waits_for_every_node_and_starts_from_the_tick(scratch):
    supervisor, plant = guarded(scratch)
    goal = signed(RunDeploymentGoal("", False, 0.0, 1))
    began = supervisor.begin_goal(*goal, 0.0, ["/deploy/coil_command"])
    assert began.accepted and began.outcome is None and supervisor.state(0.0) is SequencerState.READY
    assert supervisor.busy(0.0)
    assert supervisor.tick(0.5, ["/deploy/coil_command"]).outcome is None  # still waiting, nothing heard
    produced, now = drive(supervisor, plant, 0.5, 2 * DT)  # heard: the tick starts it
    assert supervisor.state(now) is SequencerState.RUNNING
    assert any(note.startswith("run_deployment: sspp-1p7m-3sq-2step started") for reply in produced
               for note in reply.notes)
    assert supervisor.abort(OperatorCommandRequest("abort", "", now, 0), b"", now).outcome is not None
    assert "cannot start a deployment: replayed" in supervisor.begin_goal(*goal, now).message  # recorded at its start


def test_a_goal_not_started_within_start_timeout_is_refused_with_every_reason_and_may_come_again(scratch):
    supervisor, plant = guarded(scratch, start_timeout_s=2.0)
    goal = signed(RunDeploymentGoal("", False, 0.0, 1))
    assert supervisor.begin_goal(*goal, 0.0).accepted
    assert supervisor.tick(1.9).outcome is None
    refused = supervisor.tick(2.0, ["/deploy/release_command"])
    assert refused.outcome is not None and not refused.outcome.success
    assert refused.outcome.reason.startswith("not started after waiting 2 s: actuators not reporting status: ")
    assert refused.outcome.reason.endswith("; no coil mechanism state; nothing subscribed to /deploy/release_command "
                                           "yet; no monitor report")
    assert refused.rejections == ((topics.RUN_DEPLOYMENT.name, f"run_deployment refused: {refused.outcome.reason}"),)
    assert "INPUT_REJECTED" in codes(refused) and not supervisor.busy(2.0)
    assert supervisor.begin_goal(*goal, 2.0).accepted  # never started: its counter was not recorded


def test_a_cancel_before_the_start_refuses_the_goal_and_one_after_aborts_the_run(scratch):
    supervisor, plant = guarded(scratch)
    assert supervisor.begin_goal(*signed(RunDeploymentGoal("", False, 0.0, 1)), 0.0).accepted
    cancelled = supervisor.cancel_goal(0.1)
    assert cancelled.outcome.reason == "cancelled before the deployment started"
    assert cancelled.outcome.final_state is SequencerState.READY and not supervisor.busy(0.1)
    assert supervisor.cancel_goal(0.2) == supervisor.tick(0.2) == type(cancelled)()  # nothing more to do
    _, now = drive(supervisor, plant, 0.2, DT)
    began = supervisor.begin_goal(*signed(RunDeploymentGoal("", False, now, 2)), now)
    deliver(supervisor, plant, began, now)
    assert supervisor.state(now) is SequencerState.RUNNING
    assert supervisor.cancel_goal(now).outcome.final_state is SequencerState.ABORTED
