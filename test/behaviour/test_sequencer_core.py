"""The sequencer core: nominal run, failures to safe state, monitor interlock and reactions, hold /
resume / step mode, input rejection, and randomized runs that never fire twice or out of order."""
import math
import random
from dataclasses import replace

import pytest

from deploy_ros.model.messages import (
    AckResult, ActuatorAck, CoilAction, CoilCommand, CoilState, CoilStatus, DivergenceLevel,
    DivergenceReport, ReleaseAction, ReleaseCommand, SequencerState, Stage)
from deploy_ros.sequencing import Journal, LivenessPolicy, ReactionPolicy, SequenceError, SequencerCore, replay
from deploy_ros.sequencing.liveness import COIL, Heard
from sequencing_harness import (  # noqa: F401 (scratch is a fixture)
    IdealPlant, codes, commands_of, make_core, make_sequence, ok_report, run_to_end, scratch)

ARM, FIRE, DISARM = ReleaseAction.ARM, ReleaseAction.FIRE, ReleaseAction.DISARM
SET1 = [f"set1_arm{a}" for a in range(4)]
SET2 = [f"set2_arm{a}" for a in range(4)]


def ack(command, result, reason=""):
    return ActuatorAck(stamp_s=command.stamp_s, actuator_id=command.actuator_id, command_id=command.command_id,
                       action=int(command.action), result=int(result), reason=reason)


def coil_state(state, command, now):
    return CoilState(stamp_s=now, state=int(state), last_command_id=command.command_id)


def ack_all(core, commands, result, now):
    return [core.on_ack(ack(c, result), now) for c in commands]


def at_release_step(scratch, **options):
    """A core past the uncoil step, with a live monitor, that has just sent set1's ARMs."""
    core = make_core(scratch, **options)
    core.on_monitor(ok_report(0.0), 0.0)
    uncoil = commands_of(core.start(0.0), kind=CoilCommand)[0]
    out = core.on_coil_state(coil_state(CoilStatus.EXTENDED, uncoil, 0.1), 0.1)
    return core, commands_of(out, ARM)


def keep_monitor_alive(core, start, end, step_index, period=0.5):
    """OK reports, not settled, every `period` from start to end (inclusive)."""
    now = start
    while now <= end + 1e-9:
        core.on_monitor(ok_report(now, step_index=step_index), now)
        now += period


def state(core, now=0.0):
    return core.snapshot(now).state


# ------------------------------------------------------------------------------ nominal


def test_nominal_run_uncoils_releases_set1_then_set2_then_tensions(scratch):
    core = make_core(scratch)
    plant = IdealPlant(core._sequence)
    outputs, now = run_to_end(core, plant)
    sent = [c for o in outputs for c in o.commands]
    assert [(type(c).__name__, c.action.name, getattr(c, "actuator_id", "")) for c in sent] == (
        [("CoilCommand", "UNCOIL", "")]
        + [("ReleaseCommand", "ARM", a) for a in SET1] + [("ReleaseCommand", "FIRE", a) for a in SET1]
        + [("ReleaseCommand", "ARM", a) for a in SET2] + [("ReleaseCommand", "FIRE", a) for a in SET2]
        + [("CoilCommand", "TENSION_CORDS", "")])
    ids = [c.command_id for c in sent]
    assert ids == sorted(set(ids)) and ids[0] >= 1
    snap = core.snapshot(now)
    assert (snap.state, snap.stage, snap.released_sets, snap.steps_completed) == (
        SequencerState.COMPLETE, Stage.DONE, ("set1", "set2"), 4)
    assert plant.releases == {a: 1 for a in SET1 + SET2}
    assert "COMPLETE" in codes(outputs)


def test_fire_repeats_the_arm_token_and_tokens_are_random_per_arm(scratch):
    core = make_core(scratch)
    outputs, _ = run_to_end(core, IdealPlant(core._sequence))
    arms, fires = commands_of(outputs, ARM), commands_of(outputs, FIRE)
    token_of_arm = {a.actuator_id: a.arm_token for a in arms}
    assert all(f.arm_token == token_of_arm[f.actuator_id] for f in fires)
    assert len({a.arm_token for a in arms}) == len(arms) and all(a.arm_token > 0 for a in arms)


def test_all_four_arms_are_armed_at_once_and_fired_only_when_all_accepted(scratch):
    core, arms = at_release_step(scratch)
    assert [c.actuator_id for c in arms] == SET1
    assert all(c.set_id == "set1" and c.step_index == 1 and c.expires_s == 0.1 + 1.0 for c in arms)
    outs = ack_all(core, arms[:3], AckResult.ACCEPTED, 0.2)
    assert commands_of(outs) == []
    assert core.snapshot(0.2).stage == Stage.COMMANDING
    fires = commands_of(core.on_ack(ack(arms[3], AckResult.ACCEPTED), 0.2), FIRE)
    assert [c.actuator_id for c in fires] == SET1


def test_release_step_waits_for_the_monitor_to_report_it_settled(scratch):
    core, arms = at_release_step(scratch)
    fires = commands_of(ack_all(core, arms, AckResult.ACCEPTED, 0.2), FIRE)
    ack_all(core, fires, AckResult.RELEASED, 0.3)
    snap = core.snapshot(0.3)
    assert (snap.stage, snap.released_sets) == (Stage.SETTLING, ("set1",))
    core.on_monitor(ok_report(0.4, step_index=0, settled=True), 0.4)  # another step's settling
    core.on_monitor(ok_report(0.5, step_index=1, settled=False), 0.5)
    assert core.snapshot(0.5).step_index == 1
    out = core.on_monitor(ok_report(0.6, step_index=1, settled=True), 0.6)
    assert [c.actuator_id for c in commands_of(out, ARM)] == SET2
    assert core.snapshot(0.6).step_index == 2


# ------------------------------------------------------------------- failures: safe state


def assert_fires_nothing_more(core, now, plant_commands=()):
    """After ABORTED no input makes the core send ARM, FIRE, UNCOIL or TENSION_CORDS."""
    outs = [core.start(now), core.resume(now), core.confirm_step(2, now), core.tick(now + 100),
            core.on_monitor(ok_report(now + 100, 2, True), now + 100)]
    outs += [core.on_ack(ack(c, AckResult.ACCEPTED), now + 100) for c in plant_commands]
    for command in commands_of(outs, kind=(ReleaseCommand, CoilCommand)):
        assert command.action in (DISARM, CoilAction.STOP)
    assert state(core) == SequencerState.ABORTED


def test_stuck_hairpin_ack_timeout_aborts_and_fires_nothing_more(scratch):
    core, arms = at_release_step(scratch)
    fires = commands_of(ack_all(core, arms, AckResult.ACCEPTED, 0.2), FIRE)
    ack_all(core, fires[:3], AckResult.RELEASED, 0.3)
    core.on_monitor(ok_report(0.8), 0.8)
    assert state(core) == SequencerState.RUNNING
    out = core.tick(1.21)  # FIRE sent at 0.2 with a 1.0 s ack timeout
    assert state(core) == SequencerState.ABORTED
    assert "ACK_TIMEOUT" in codes(out) and "set1_arm3" in core.snapshot(1.21).reason
    assert commands_of(out) == []  # everything armed was fired: nothing to disarm
    assert_fires_nothing_more(core, 1.3, arms)


def heard(last_heard=None, silent=None) -> Heard:
    """What the supervisor would tell the core: nothing silent unless told, each source last heard
    when `last_heard` says (default: never)."""
    return Heard(silent or {}, 2.0, last_heard or {})


def test_an_arm_unanswered_holds_disarms_and_arms_again_once_the_silent_actuators_are_heard(scratch):
    core, arms = at_release_step(scratch)
    ack_all(core, arms[:2], AckResult.ACCEPTED, 0.2)
    core.on_monitor(ok_report(0.9), 0.9)
    out = core.tick(1.11)
    disarms = commands_of(out, DISARM)
    assert [c.actuator_id for c in disarms] == SET1 and state(core) == SequencerState.HOLD
    assert all(c.arm_token == 0 for c in disarms) and "ACK_TIMEOUT" in codes(out)
    assert core.snapshot(1.11).reason == "ARM sent, awaiting ACCEPTED: no acknowledgement within 1 s from set1_arm2, set1_arm3"
    everyone_before = {actuator: 1.0 for actuator in SET1}
    for now in (1.2, 2.5, 4.0):  # nothing heard of set1_arm2/3 since the hold: held, whatever the monitor says
        core.on_monitor(ok_report(now, 1), now)
        assert commands_of(core.on_liveness(heard(everyone_before), now)) == [] and state(core) == SequencerState.HOLD
    heard_again = dict(everyone_before, set1_arm2=4.1, set1_arm3=4.1)
    core.on_monitor(ok_report(4.2, 1), 4.2)
    assert commands_of(core.on_liveness(heard(heard_again), 4.2)) == []  # heard: resumes after resume_after_s
    core.on_monitor(ok_report(5.2, 1), 5.2)
    out = core.on_liveness(heard(heard_again), 5.21)
    rearm = commands_of(out, ARM)
    assert state(core) == SequencerState.RUNNING and [c.actuator_id for c in rearm] == SET1
    assert [e.detail for e in out.events if e.code == "RESUMED"] == [
        "resumed by itself: everything heard again for 1 s (made safe by a hold; its commands go out again on resume)"]
    assert {c.arm_token for c in rearm}.isdisjoint({c.arm_token for c in arms})
    fires = commands_of(ack_all(core, rearm, AckResult.ACCEPTED, 5.3), FIRE)
    assert [c.actuator_id for c in fires] == SET1


def test_a_hold_for_a_stale_monitor_resumes_by_itself_once_the_monitor_has_been_back_for_resume_after_s(scratch):
    core = make_core(scratch)
    core.on_monitor(ok_report(0.0), 0.0)
    uncoil = commands_of(core.start(0.0), kind=CoilCommand)[0]
    out = core.on_liveness(heard(), 1.2)
    assert state(core) == SequencerState.HOLD and "monitor silent" in core.snapshot(1.2).reason
    assert [c.action for c in commands_of(out, kind=CoilCommand)] == [CoilAction.STOP]
    core.on_monitor(ok_report(1.5), 1.5)
    core.on_liveness(heard(), 1.5)
    core.on_monitor(ok_report(2.1, level=DivergenceLevel.STALE), 2.1)  # STALE again: the count starts over
    assert state(core) == SequencerState.HOLD
    for now in (2.4, 2.9, 3.39):
        core.on_monitor(ok_report(now), now)
        assert state(core) == SequencerState.HOLD and not commands_of(core.on_liveness(heard(), now))
    core.on_monitor(ok_report(3.41), 3.41)
    again = commands_of(core.on_liveness(heard(), 3.41), kind=CoilCommand)
    assert state(core) == SequencerState.RUNNING and [c.action for c in again] == [CoilAction.UNCOIL]
    assert again[0].command_id > uncoil.command_id


def test_with_resume_after_0_a_hold_for_lost_liveness_waits_for_an_operator(scratch):
    core = make_core(scratch, liveness=LivenessPolicy(resume_after_s=0.0))
    core.on_monitor(ok_report(0.0), 0.0)
    core.start(0.0)
    core.on_liveness(heard(), 1.2)
    for now in (1.5, 3.0, 9.0):
        core.on_monitor(ok_report(now), now)
        core.on_liveness(heard(), now)
    assert state(core) == SequencerState.HOLD
    assert core.resume(9.1).accepted and state(core) == SequencerState.RUNNING


def test_a_step_held_for_lost_liveness_longer_than_the_hold_timeout_in_all_aborts_saying_why(scratch):
    core = make_core(scratch, liveness=LivenessPolicy(resume_after_s=0.5, hold_timeout_s=3.0))
    core.on_monitor(ok_report(0.0), 0.0)
    core.start(0.0)
    lost = heard(silent={COIL: 2.1})
    core.on_liveness(lost, 1.0)  # held 1.0 .. 2.0, resumed by itself 0.5 s after everything was heard again
    assert state(core) == SequencerState.HOLD and core.snapshot(1.0).reason.startswith(
        "actuator status lost: coil_mechanism (silent 2.1 s)")
    for now in (1.5, 2.0):
        core.on_monitor(ok_report(now), now)
        core.on_liveness(heard(), now)
    assert state(core) == SequencerState.RUNNING
    core.on_liveness(lost, 3.0)  # held again: 2 s more is all the step may be held
    for now in (3.5, 4.0, 4.5, 4.95):
        core.on_monitor(ok_report(now), now)
        core.on_liveness(lost, now)
    assert state(core) == SequencerState.HOLD
    core.on_monitor(ok_report(5.1), 5.1)
    out = core.on_liveness(lost, 5.1)
    assert state(core) == SequencerState.ABORTED and "ABORTED" in codes(out)
    assert core.snapshot(5.1).reason == ("held 3.1 s in step 0 'uncoil' for lost liveness, longer than "
                                         "liveness_hold_timeout_s = 3 s: actuator status lost: coil_mechanism (silent 2.1 s)")
    assert_fires_nothing_more(core, 5.2)


def test_a_divergence_during_a_hold_for_lost_liveness_leaves_the_hold_to_an_operator(scratch):
    core = make_core(scratch)
    core.on_monitor(ok_report(0.0), 0.0)
    core.start(0.0)
    core.on_liveness(heard(), 1.2)  # monitor silent: held for lost liveness
    out = core.on_monitor(ok_report(1.3, level=DivergenceLevel.WARN), 1.3)
    assert "HOLD" in codes(out) and core.snapshot(1.3).reason.endswith("(while held for lost liveness)")
    for now in (1.5, 2.5, 3.5):
        core.on_monitor(ok_report(now), now)
        core.on_liveness(heard(), now)
    assert state(core) == SequencerState.HOLD  # a person resumes a divergence's hold
    assert core.resume(3.6).accepted


@pytest.mark.parametrize("result", [AckResult.REJECTED, AckResult.FAILED])
def test_nack_of_arm_aborts_and_disarms_the_others(scratch, result):
    core, arms = at_release_step(scratch)
    core.on_ack(ack(arms[0], AckResult.ACCEPTED), 0.2)
    out = core.on_ack(ack(arms[1], result, "bad token"), 0.2)
    assert state(core) == SequencerState.ABORTED and "bad token" in core.snapshot(0.2).reason
    assert [c.actuator_id for c in commands_of(out, DISARM)] == SET1  # the refusing one too: harmless
    assert "NACK" in codes(out)
    assert_fires_nothing_more(core, 0.3, arms)


def test_nack_of_fire_aborts(scratch):
    core, arms = at_release_step(scratch)
    fires = commands_of(ack_all(core, arms, AckResult.ACCEPTED, 0.2), FIRE)
    out = core.on_ack(ack(fires[2], AckResult.FAILED, "mechanism"), 0.3)
    assert state(core) == SequencerState.ABORTED and commands_of(out) == []
    assert_fires_nothing_more(core, 0.4)


def test_coil_jam_aborts_and_stops_the_coil(scratch):
    core = make_core(scratch)
    core.on_monitor(ok_report(0.0), 0.0)
    uncoil = commands_of(core.start(0.0), kind=CoilCommand)[0]
    assert (uncoil.action, uncoil.rate_rad_s, uncoil.target_extension) == (CoilAction.UNCOIL, 0.5, 1.0)
    core.on_coil_state(coil_state(CoilStatus.UNCOILING, uncoil, 0.5), 0.5)
    out = core.on_coil_state(CoilState(stamp_s=1.0, state=int(CoilStatus.JAMMED), last_command_id=1,
                                       fault="drum stalled"), 1.0)
    assert [c.action for c in commands_of(out, kind=CoilCommand)] == [CoilAction.STOP]
    assert state(core) == SequencerState.ABORTED and "drum stalled" in core.snapshot(1.0).reason
    assert_fires_nothing_more(core, 1.1)


def test_a_coil_state_the_drum_cannot_be_in_is_refused_and_ends_no_uncoil(scratch):
    core = make_core(scratch)
    core.on_monitor(ok_report(0.0), 0.0)
    uncoil = commands_of(core.start(0.0), kind=CoilCommand)[0]  # 0.5 rad/s
    genuine = [CoilState(stamp_s=t, state=int(CoilStatus.UNCOILING), drum_angle_rad=0.5 * t, extension=0.05 * t,
                         rate_rad_s=0.5, last_command_id=uncoil.command_id) for t in (0.5, 1.0, 2.0, 3.0)]
    for coil in genuine:
        core.on_monitor(ok_report(coil.stamp_s), coil.stamp_s)
        assert core.on_coil_state(coil, coil.stamp_s).accepted
    forged = {  # an EXTENDED with the genuine command id, 0.1 s after the drum was at extension 0.15
        "drum turned": CoilState(3.1, int(CoilStatus.EXTENDED), drum_angle_rad=10.0, extension=1.0, rate_rad_s=0.0,
                                 last_command_id=uncoil.command_id),
        "where the drum has shown": CoilState(3.1, int(CoilStatus.EXTENDED), drum_angle_rad=1.55, extension=1.0,
                                              rate_rad_s=0.0, last_command_id=uncoil.command_id),
    }
    for reason, coil in forged.items():
        out = core.on_coil_state(coil, 3.1)
        assert not out.accepted and reason in out.message and "implausible" in out.message
    assert state(core) == SequencerState.RUNNING and core.snapshot(3.1).step_index == 0


def test_coil_rejection_aborts_and_a_coil_command_unanswered_holds_for_the_coil(scratch):
    core = make_core(scratch, journal_name="a.jsonl")
    uncoil = commands_of(core.start(0.0), kind=CoilCommand)[0]
    core.on_coil_state(CoilState(stamp_s=0.1, state=int(CoilStatus.IDLE), last_rejected_command_id=uncoil.command_id),
                       0.1)
    assert state(core) == SequencerState.ABORTED
    core = make_core(scratch, journal_name="b.jsonl")
    core.start(0.0)
    core.on_monitor(ok_report(1.0), 1.0)
    out = core.tick(2.01)
    assert state(core) == SequencerState.HOLD and "ACK_TIMEOUT" in codes(out)
    assert [c.action for c in commands_of(out, kind=CoilCommand)] == [CoilAction.STOP]
    core.on_monitor(ok_report(2.5), 2.5)
    core.on_liveness(heard({COIL: 1.9}), 2.5)
    core.on_monitor(ok_report(3.6), 3.6)
    assert not commands_of(core.on_liveness(heard({COIL: 1.9}), 3.6))  # the coil not heard since the hold
    core.on_liveness(heard({COIL: 3.7}), 3.7)
    core.on_monitor(ok_report(4.6), 4.6)
    out = core.on_liveness(heard({COIL: 4.6}), 4.71)
    assert [c.action for c in commands_of(out, kind=CoilCommand)] == [CoilAction.UNCOIL]


def test_settle_timeout_aborts_by_default(scratch):
    core, arms = at_release_step(scratch)
    fires = commands_of(ack_all(core, arms, AckResult.ACCEPTED, 0.2), FIRE)
    ack_all(core, fires, AckResult.RELEASED, 0.3)
    keep_monitor_alive(core, 0.3, 10.3, step_index=1)
    assert state(core) == SequencerState.RUNNING
    out = core.tick(10.31)
    assert state(core) == SequencerState.ABORTED and "SETTLE_TIMEOUT" in codes(out)


def test_settle_timeout_can_hold_and_resume_reopens_the_window(scratch):
    core, arms = at_release_step(scratch, policy=ReactionPolicy(settle_timeout="hold"))
    fires = commands_of(ack_all(core, arms, AckResult.ACCEPTED, 0.2), FIRE)
    ack_all(core, fires, AckResult.RELEASED, 0.3)
    keep_monitor_alive(core, 0.3, 10.3, step_index=1)
    core.tick(10.31)
    assert state(core) == SequencerState.HOLD and "did not settle" in core.snapshot(10.31).reason
    keep_monitor_alive(core, 10.31, 12.0, step_index=1)
    assert core.resume(12.0).accepted and state(core) == SequencerState.RUNNING
    keep_monitor_alive(core, 12.0, 21.9, step_index=1)
    assert state(core) == SequencerState.RUNNING  # a fresh 10 s window from 12.0
    core.on_monitor(ok_report(21.95, 1, settled=True), 21.95)
    assert core.snapshot(21.95).step_index == 2


# ------------------------------------------------------------------- monitor: interlock


def test_no_arm_without_a_monitor_report(scratch):
    core = make_core(scratch)
    uncoil = commands_of(core.start(0.0), kind=CoilCommand)[0]
    out = core.on_coil_state(coil_state(CoilStatus.EXTENDED, uncoil, 0.1), 0.1)
    assert commands_of(out) == [] and state(core) == SequencerState.HOLD
    assert "no monitor report" in core.snapshot(0.1).reason
    assert not core.resume(0.2).accepted
    core.on_monitor(ok_report(0.3), 0.3)
    out = core.resume(0.3)
    assert out.accepted and [c.actuator_id for c in commands_of(out, ARM)] == SET1


@pytest.mark.parametrize("level", [DivergenceLevel.STALE, DivergenceLevel.FATAL])
def test_no_fire_while_the_monitor_is_stale_or_fatal(scratch, level):
    policy = ReactionPolicy(stale="continue", fatal="hold")
    core, arms = at_release_step(scratch, policy=policy)
    out = [core.on_monitor(ok_report(0.15, level=level), 0.15)] + ack_all(core, arms, AckResult.ACCEPTED, 0.2)
    assert commands_of(out, FIRE) == []
    assert state(core) == SequencerState.HOLD and level.name in core.snapshot(0.2).reason
    assert [c.actuator_id for c in commands_of(out, DISARM)] == SET1


def test_silent_monitor_holds_before_firing_and_resume_rearms_with_new_tokens(scratch):
    core, arms = at_release_step(scratch)  # last report at 0.0, monitor_timeout_s = 1.0
    ack_all(core, arms[:3], AckResult.ACCEPTED, 0.5)
    out = core.on_ack(ack(arms[3], AckResult.ACCEPTED), 1.05)
    assert commands_of(out, FIRE) == [] and state(core) == SequencerState.HOLD
    assert "silent" in core.snapshot(1.05).reason
    assert [c.actuator_id for c in commands_of(out, DISARM)] == SET1
    core.on_monitor(ok_report(1.2), 1.2)
    rearm = commands_of(core.resume(1.2), ARM)
    assert [c.actuator_id for c in rearm] == SET1
    assert {c.arm_token for c in rearm}.isdisjoint({c.arm_token for c in arms})
    fires = commands_of(ack_all(core, rearm, AckResult.ACCEPTED, 1.3), FIRE)
    assert [f.arm_token for f in fires] == [c.arm_token for c in rearm]


def test_silent_monitor_holds_a_running_step_per_policy(scratch):
    core = make_core(scratch)
    core.on_monitor(ok_report(0.0), 0.0)
    core.start(0.0)
    core.tick(0.9)
    assert state(core) == SequencerState.RUNNING
    out = core.tick(1.2)
    assert state(core) == SequencerState.HOLD and "MONITOR_STALE" in codes(out)
    assert [c.action for c in commands_of(out, kind=CoilCommand)] == [CoilAction.STOP]


def test_old_measurements_count_as_stale(scratch):
    core, arms = at_release_step(scratch)
    old = DivergenceReport(stamp_s=0.15, level=int(DivergenceLevel.OK), step_index=1, step_settled=False,
                           measurement_age_s=2.5)
    core.on_monitor(old, 0.15)
    assert state(core) == SequencerState.HOLD and "measurement 2.5 s old" in core.snapshot(0.15).reason


def test_fatal_aborts_by_default(scratch):
    core, arms = at_release_step(scratch)
    out = core.on_monitor(ok_report(0.15, 1, level=DivergenceLevel.FATAL), 0.15)
    assert state(core) == SequencerState.ABORTED
    assert [c.actuator_id for c in commands_of(out, DISARM)] == SET1


def test_inner_square_incomplete_warn_holds_then_resume_after_recovery(scratch):
    core, arms = at_release_step(scratch)
    fires = commands_of(ack_all(core, arms, AckResult.ACCEPTED, 0.2), FIRE)
    ack_all(core, fires, AckResult.RELEASED, 0.3)
    warn = DivergenceReport(stamp_s=0.5, level=int(DivergenceLevel.WARN), step_index=1, step_settled=False,
                            measurement_age_s=0.02, summary="square 1 inner_fold diverged on 4 arms")
    out = core.on_monitor(warn, 0.5)
    assert state(core) == SequencerState.HOLD and "square 1 inner_fold" in core.snapshot(0.5).reason
    assert "DIVERGENCE" in codes(out) and commands_of(out) == []
    repeated = core.on_monitor(warn, 0.6)
    assert "DIVERGENCE" not in codes(repeated)  # events on change only
    refused = core.resume(0.6)
    assert not refused.accepted and "WARN" in refused.message
    core.tick(30.0)  # the settle window is suspended while held
    core.on_monitor(ok_report(30.0, 1, settled=True), 30.0)
    assert state(core) == SequencerState.HOLD
    out = core.resume(30.05)
    assert out.accepted and [c.actuator_id for c in commands_of(out, ARM)] == SET2


def test_warn_can_be_configured_to_continue(scratch):
    core, arms = at_release_step(scratch, policy=ReactionPolicy(warn="continue"))
    core.on_monitor(ok_report(0.15, 1, level=DivergenceLevel.WARN), 0.15)
    fires = commands_of(ack_all(core, arms, AckResult.ACCEPTED, 0.2), FIRE)
    assert len(fires) == 4 and state(core) == SequencerState.RUNNING


def test_reaction_policy_rejects_continue_on_fatal_and_unknown_names():
    with pytest.raises(ValueError):
        ReactionPolicy(fatal="continue")
    with pytest.raises(ValueError):
        ReactionPolicy(warn="shrug")
    assert ReactionPolicy(stale="abort").stale == "abort"


# ------------------------------------------------------------------ hold, resume, step mode


def test_operator_hold_while_arming_disarms_and_resume_rearms(scratch):
    core, arms = at_release_step(scratch)
    core.on_ack(ack(arms[0], AckResult.ACCEPTED), 0.2)
    out = core.hold("look at arm 2", 0.3)
    assert out.accepted and [c.actuator_id for c in commands_of(out, DISARM)] == SET1
    snap = core.snapshot(0.3)
    assert (snap.state, snap.stage, snap.reason) == (SequencerState.HOLD, Stage.NONE, "operator: look at arm 2")
    late = ack_all(core, arms[1:], AckResult.ACCEPTED, 0.4)  # of the superseded round: noted, nothing more
    assert all(o.accepted for o in late) and commands_of(late) == []
    core.on_monitor(ok_report(0.5), 0.5)
    assert len(commands_of(core.resume(0.5), ARM)) == 4


def test_hold_while_firing_still_counts_the_acks_and_their_timeout(scratch):
    core, arms = at_release_step(scratch)
    fires = commands_of(ack_all(core, arms, AckResult.ACCEPTED, 0.2), FIRE)
    out = core.hold("", 0.25)
    assert commands_of(out) == []
    ack_all(core, fires, AckResult.RELEASED, 0.3)
    assert core.snapshot(0.3).released_sets == ("set1",)
    assert core.snapshot(0.3).stage == Stage.SETTLING
    core2, arms2 = at_release_step(scratch, journal_name="other.jsonl")
    fires2 = commands_of(ack_all(core2, arms2, AckResult.ACCEPTED, 0.2), FIRE)
    core2.hold("", 0.25)
    core2.on_monitor(ok_report(1.0), 1.0)
    core2.tick(1.21)
    assert state(core2) == SequencerState.ABORTED and fires2


def test_hold_during_uncoil_stops_the_coil_and_resume_uncoils_again(scratch):
    core = make_core(scratch)
    core.on_monitor(ok_report(0.0), 0.0)
    uncoil = commands_of(core.start(0.0), kind=CoilCommand)[0]
    core.on_coil_state(coil_state(CoilStatus.UNCOILING, uncoil, 0.2), 0.2)
    stop = commands_of(core.hold("wind", 0.3), kind=CoilCommand)
    assert [c.action for c in stop] == [CoilAction.STOP]
    core.on_monitor(ok_report(0.4), 0.4)
    again = commands_of(core.resume(0.4), kind=CoilCommand)
    assert [c.action for c in again] == [CoilAction.UNCOIL] and again[0].command_id > stop[0].command_id
    core.on_coil_state(coil_state(CoilStatus.EXTENDED, uncoil, 0.5), 0.5)  # answers the old command
    assert core.snapshot(0.5).step_index == 0
    core.on_coil_state(coil_state(CoilStatus.EXTENDED, again[0], 0.6), 0.6)
    assert core.snapshot(0.6).step_index == 1


def test_operator_abort_during_uncoil_stops_the_coil(scratch):
    core = make_core(scratch)
    core.start(0.0)
    out = core.abort("test", 0.1)
    assert [c.action for c in commands_of(out, kind=CoilCommand)] == [CoilAction.STOP]
    assert core.snapshot(0.1).reason == "operator: test"
    assert not core.abort("again", 0.2).accepted


def test_step_mode_waits_for_confirmation_of_each_step(scratch):
    core = make_core(scratch)
    core.on_monitor(ok_report(0.0), 0.0)
    out = core.start(0.0, step_mode=True)
    assert commands_of(out) == [] and state(core) == SequencerState.AWAITING_CONFIRM
    assert core.snapshot(0.0).step_mode
    wrong = core.confirm_step(1, 0.1)
    assert not wrong.accepted and "step 0 awaits" in wrong.message
    uncoil = commands_of(core.confirm_step(0, 0.1), kind=CoilCommand)[0]
    out = core.on_coil_state(coil_state(CoilStatus.EXTENDED, uncoil, 0.2), 0.2)
    assert commands_of(out) == [] and state(core) == SequencerState.AWAITING_CONFIRM
    core.hold("", 0.3)
    core.on_monitor(ok_report(0.4), 0.4)
    core.resume(0.4)
    assert state(core) == SequencerState.AWAITING_CONFIRM
    assert len(commands_of(core.confirm_step(1, 0.4), ARM)) == 4


def test_full_step_mode_run_completes(scratch):
    core = make_core(scratch)
    outputs, now = run_to_end(core, IdealPlant(core._sequence), step_mode=True)
    assert state(core) == SequencerState.COMPLETE
    assert codes(outputs).count("AWAITING_CONFIRM") == 4 and codes(outputs).count("CONFIRMED") == 4


def test_unexpected_already_released_warns_but_counts(scratch):
    core, arms = at_release_step(scratch)
    out = core.on_ack(ack(arms[2], AckResult.ALREADY_RELEASED), 0.2)
    assert "UNEXPECTED_RELEASE" in codes(out)
    fires = commands_of(ack_all(core, [a for a in arms if a is not arms[2]], AckResult.ACCEPTED, 0.2), FIRE)
    assert [f.actuator_id for f in fires] == [SET1[0], SET1[1], SET1[3]]
    ack_all(core, fires, AckResult.RELEASED, 0.3)
    assert core.snapshot(0.3).released_sets == ("set1",)


def test_an_actuator_reported_out_by_an_older_command_is_not_fired(scratch):
    core, arms = at_release_step(scratch)
    core.hold("", 0.2)
    core.on_monitor(ok_report(0.3), 0.3)
    rearm = commands_of(core.resume(0.3), ARM)
    core.on_ack(ack(arms[0], AckResult.ALREADY_RELEASED), 0.35)  # the superseded ARM's answer
    fires = commands_of(ack_all(core, rearm, AckResult.ACCEPTED, 0.4), FIRE)
    assert [f.actuator_id for f in fires] == SET1[1:]


def test_snapshot_reports_progress(scratch):
    core, arms = at_release_step(scratch)
    snap = core.snapshot(0.6)
    assert (snap.step_index, snap.step_id, snap.step_kind, snap.step_count, snap.steps_completed) == (
        1, "release_set1", "release", 4, 1)
    assert math.isclose(snap.step_elapsed_s, 0.5) and math.isclose(snap.elapsed_s, 0.6)
    assert snap.sequence_checksum.startswith("sha256:") and snap.sequence_id == "sspp-1p7m-3sq-2step"


def test_invalid_sequence_is_refused_by_the_core(scratch):
    sequence = make_sequence(scratch)
    tampered = replace(sequence, declared_checksum="sha256:" + "0" * 64)
    with pytest.raises(SequenceError, match="checksum mismatch"):
        SequencerCore(tampered, Journal.open(scratch / "j.jsonl", sequence, 0.0), 0.0)


# ----------------------------------------------------------------------- input rejection


def bad_inputs(arms):
    arm = arms[0]
    return [
        ("unknown command id", lambda c, t: c.on_ack(ActuatorAck(t, arm.actuator_id, 999, 1, 0), t)),
        ("went to", lambda c, t: c.on_ack(ActuatorAck(t, "set1_arm1", arm.command_id, 1, 0), t)),
        ("says action", lambda c, t: c.on_ack(ActuatorAck(t, arm.actuator_id, arm.command_id, 2, 1), t)),
        ("not an answer to ARM", lambda c, t: c.on_ack(ActuatorAck(t, arm.actuator_id, arm.command_id, 1, 1), t)),
        ("result 9", lambda c, t: c.on_ack(ActuatorAck(t, arm.actuator_id, arm.command_id, 1, 9), t)),
        ("not an integer", lambda c, t: c.on_ack(ActuatorAck(t, arm.actuator_id, 2.0, 1, 0), t)),
        ("not finite", lambda c, t: c.on_ack(ActuatorAck(math.nan, arm.actuator_id, arm.command_id, 1, 0), t)),
        ("not a finite number", lambda c, t: c.tick(math.nan)),
        ("not a finite number", lambda c, t: c.on_ack(ack(arm, AckResult.ACCEPTED), math.inf)),
        ("monotonic", lambda c, t: c.on_ack(ack(arm, AckResult.ACCEPTED), t - 1.0)),
        ("level", lambda c, t: c.on_monitor(ok_report(t, level=7), t)),
        ("measurement_age_s", lambda c, t: c.on_monitor(DivergenceReport(t, 0, 1, True, math.nan), t)),
        ("step_settled", lambda c, t: c.on_monitor(DivergenceReport(t, 0, 1, "yes", 0.0), t)),
        ("step_index", lambda c, t: c.on_monitor(DivergenceReport(t, 0, -1, True, 0.0), t)),
        ("coil state", lambda c, t: c.on_coil_state(CoilState(t, 42), t)),
        ("extension", lambda c, t: c.on_coil_state(CoilState(t, 2, extension=math.inf), t)),
        ("cannot start", lambda c, t: c.start(t)),
        ("no step awaits", lambda c, t: c.confirm_step(1, t)),
        ("cannot resume", lambda c, t: c.resume(t)),
        ("reason must be a string", lambda c, t: c.hold(None, t)),
        ("longer than 500", lambda c, t: c.hold("x" * 501, t)),
        ("report stamped 0.900 s in the future", lambda c, t: c.on_monitor(ok_report(1.0), t)),
        ("report stamp -1.400 is stale", lambda c, t: c.on_monitor(ok_report(t - 1.5), t)),
        ("repeated or out of order", lambda c, t: c.on_monitor(ok_report(0.0), t)),
        ("coil state stamp", lambda c, t: c.on_coil_state(CoilState(0.1, 2), t)),
        ("ack stamp", lambda c, t: c.on_ack(ActuatorAck(t - 1.0, arm.actuator_id, arm.command_id, 1, 0), t)),
        ("not an ActuatorAck", lambda c, t: c.on_ack("ack", t)),
    ]


def test_bad_inputs_are_rejected_with_a_reason_and_change_nothing(scratch):
    core, arms = at_release_step(scratch)
    journal = scratch / "journal.jsonl"
    for expected, make_input in bad_inputs(arms):
        before, records = core.snapshot(0.1), journal.read_bytes()
        out = make_input(core, 0.1)
        assert not out.accepted and expected in out.message, (expected, out.message)
        assert codes(out) == ["INPUT_REJECTED"] and out.commands == ()
        assert core.snapshot(0.1) == before and journal.read_bytes() == records
    core.on_ack(ack(arms[0], AckResult.ACCEPTED), 0.1)
    duplicate = core.on_ack(ack(arms[0], AckResult.ACCEPTED), 0.1)
    assert not duplicate.accepted and "duplicate" in duplicate.message


# --------------------------------------------------------------- randomized: never twice


class ChaosPlant:
    """Hardware that answers late, twice, wrongly or never, in random order, and a monitor that
    goes WARN, FATAL, STALE or silent, with operators pressing buttons: looking for a double or
    out-of-order fire. Mostly well behaved, so that runs get deep into the sequence."""

    def __init__(self, rng):
        self.rng = rng
        self.pending: list = []  # replies not delivered yet
        self.delivered: list = []

    def take(self, commands):
        rng = self.rng
        for command in commands:
            if rng.random() < 0.02:
                continue  # lost
            if isinstance(command, CoilCommand):
                if command.action != CoilAction.STOP:
                    done = CoilStatus.EXTENDED if command.action == CoilAction.UNCOIL else CoilStatus.TENSIONED
                    state = CoilStatus.JAMMED if rng.random() < 0.01 else done
                    self.pending.append(CoilState(command.stamp_s, int(state), last_command_id=command.command_id))
                continue
            good = {ARM: AckResult.ACCEPTED, FIRE: AckResult.RELEASED, DISARM: AckResult.ACCEPTED}[command.action]
            self.pending.append(ack(command, good if rng.random() < 0.97 else rng.choice(list(AckResult))))

    def next_input(self, core, now, sent):
        """One random input: (function giving it to the core, the report or ack it carries, or None)."""
        rng = self.rng
        snap = core.snapshot(now)
        choices = {"deliver": 40 if self.pending else 0, "duplicate": 3 if self.delivered else 0,
                   "foreign": 3 if sent else 0, "monitor": 35, "hold": 2, "resume": 6, "abort": 0.3,
                   "confirm": 6, "start": 1, "liveness": 15}
        choice = rng.choices(list(choices), weights=list(choices.values()))[0]
        if choice == "deliver":
            reply = self.pending.pop(rng.randrange(len(self.pending)))
            self.delivered.append(reply)
            return self._feed(core, reply, now), reply
        if choice == "duplicate":
            reply = rng.choice(self.delivered)
            return self._feed(core, reply, now), reply
        if choice == "foreign":
            victim = rng.choice(sent)
            foreign = ActuatorAck(now, rng.choice(SET1 + SET2 + ["stranger"]),
                                  victim.command_id + rng.choice([0, 0, 1000]), rng.choice([1, 2, 3]),
                                  int(rng.choice(list(AckResult))))
            return self._feed(core, foreign, now), foreign
        if choice == "monitor":
            level = rng.choices(list(DivergenceLevel), weights=[92, 4, 0.5, 3.5])[0]
            index = snap.step_index if rng.random() < 0.95 else rng.randrange(4)
            report = ok_report(now, index, rng.random() < 0.5, level)
            return (lambda: core.on_monitor(report, now)), report
        if choice == "liveness":  # now and then an actuator or the coil silent; each heard lately or not
            silent = {source: 2.5 for source in rng.sample(SET1 + SET2 + [COIL], 1) if rng.random() < 0.1}
            last = {source: now - rng.choice([0.1, 0.1, 0.1, 3.0]) for source in SET1 + SET2 + [COIL]}
            return (lambda: core.on_liveness(Heard(silent, 2.0, last), now)), None
        if choice == "confirm":
            index = snap.step_index if rng.random() < 0.9 else rng.randrange(5)
            return (lambda: core.confirm_step(index, now)), None
        if choice == "start":
            step_mode = rng.random() < 0.3
            return (lambda: core.start(now, step_mode=step_mode)), None
        return {"hold": lambda: core.hold("chaos", now), "resume": lambda: core.resume(now),
                "abort": lambda: core.abort("chaos", now)}[choice], None

    @staticmethod
    def _feed(core, reply, now):
        if isinstance(reply, CoilState):
            return lambda: core.on_coil_state(reply, now)
        return lambda: core.on_ack(reply, now)


def check_invariants(sequence, history):
    """history: (Outputs, whether the monitor allowed ARM/FIRE then, actuator whose release the input
    acknowledged or None) per input, in order."""
    fires_per_actuator, arm_token, released = {}, {}, set()
    set_order = [s.set_id for s in sequence.steps if s.kind == "release"]
    fired_set_rank = -1
    ids = []
    aborted = False
    for out, interlock_ok, released_now in history:
        released.add(released_now)
        for command in out.commands:
            ids.append(command.command_id)
            if aborted:
                assert command.action in (DISARM, CoilAction.STOP), "a command after ABORTED"
            if not isinstance(command, ReleaseCommand):
                continue
            if command.action in (ARM, FIRE):
                assert interlock_ok, f"{command.action.name} while the monitor was silent, stale or fatal"
            if command.action == ARM:
                arm_token[command.actuator_id] = command.arm_token
            elif command.action == FIRE:
                fires_per_actuator[command.actuator_id] = fires_per_actuator.get(command.actuator_id, 0) + 1
                assert fires_per_actuator[command.actuator_id] == 1, f"second FIRE to {command.actuator_id}"
                assert command.arm_token == arm_token[command.actuator_id]
                rank = set_order.index(command.set_id)
                assert rank >= fired_set_rank, f"{command.set_id} fired after a later set"
                if rank > fired_set_rank:
                    # a new set fires only once every earlier set is acknowledged released
                    assert all(a in released for s in set_order[:rank] for a in sequence.actuator_sets[s])
                fired_set_rank = rank
        if any(e.code == "ABORTED" for e in out.events):
            aborted = True
    assert ids == sorted(ids) and len(ids) == len(set(ids)), "command ids not strictly increasing"
    return fires_per_actuator


def monitor_allows_fire(last_report, received_at, now, timeout=1.0):
    return (last_report is not None and now - received_at <= timeout
            and last_report.level in (DivergenceLevel.OK, DivergenceLevel.WARN)
            and last_report.measurement_age_s <= timeout)


@pytest.mark.parametrize("seed", range(120))
def test_random_runs_never_fire_twice_or_out_of_order(scratch, seed):
    rng = random.Random(seed)
    policy = ReactionPolicy(warn=rng.choice(["hold", "continue"]), stale=rng.choice(["hold", "continue"]),
                            fatal=rng.choice(["hold", "abort"]), settle_timeout=rng.choice(["hold", "abort"]))
    core = make_core(scratch, policy=policy)
    plant = ChaosPlant(rng)
    last_report, received_at = ok_report(0.0), 0.0
    core.on_monitor(last_report, 0.0)
    history = [(core.start(0.0, step_mode=rng.random() < 0.3), True, None)]
    sent = list(history[0][0].commands)
    plant.take(sent)
    now = 0.0
    for _ in range(400):
        dt = rng.choices([0.0, 0.01, 0.05, 0.1, 0.6, 1.5], weights=[30, 30, 20, 17, 2, 1])[0]
        now += dt
        give_input, carried = plant.next_input(core, now, sent)
        before = core.snapshot(now)
        out = give_input()
        if not out.accepted and dt == 0.0:
            assert core.snapshot(now) == before, "a rejected input changed the state"
        if isinstance(carried, DivergenceReport) and out.accepted:
            last_report, received_at = carried, now
        released_now = carried.actuator_id if (isinstance(carried, ActuatorAck) and out.accepted
                                               and carried.result in (1, 2)) else None
        history.append((out, monitor_allows_fire(last_report, received_at, now), released_now))
        sent += out.commands
        plant.take(out.commands)
        if core.snapshot(now).state in (SequencerState.COMPLETE, SequencerState.ABORTED) and rng.random() < 0.1:
            break
    fires = check_invariants(core._sequence, history)
    journal = replay(scratch / "journal.jsonl")
    assert journal.fired_actuators == set(fires)
    assert core.snapshot(now).released_sets == journal.released_sets


def test_start_problem_tells_a_start_to_wait_for_a_verdict_about_its_step_an_arm_could_go_out_on(scratch):
    core = make_core(scratch, monitor_timeout_s=1.0)
    assert core.start_problem(0.0) == "no monitor report received"
    core.on_monitor(ok_report(0.1, level=DivergenceLevel.STALE), 0.1)  # monitor up, no measurements yet
    assert "STALE" in core.start_problem(0.2)
    core.on_monitor(ok_report(0.25, step_index=2), 0.25)  # still judging a previous sequencer's step
    assert core.start_problem(0.3) == "the monitor judges step 2; the sequence begins at step 0"
    core.on_monitor(ok_report(0.3), 0.3)
    assert core.start_problem(0.4) == ""
    assert "silent" in core.start_problem(1.5)  # asked later, without an input in between
    assert core.start_problem(0.5) == ""  # asking changed nothing, not even the core's time
    assert core.snapshot(0.5).state is SequencerState.READY
