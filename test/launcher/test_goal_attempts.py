"""The launcher's decisions about its goal and the sequencer's silence, with explicit times: when a
goal is sent again (no answer; the sequencer restarted), when the run ends without a result, and
when the launcher says it has lost sight of the sequencer (deploy_ros.launcher.attempts, .silence)."""
import pytest

from deploy_ros.launcher.attempts import GoalAttempts
from deploy_ros.launcher.silence import SequencerSilence
from deploy_ros.model.messages import SequencerState

READY, RUNNING, HOLD = SequencerState.READY, SequencerState.RUNNING, SequencerState.HOLD
COMPLETE, ABORTED, SAFE_HOLD, IDLE = (SequencerState.COMPLETE, SequencerState.ABORTED, SequencerState.SAFE_HOLD,
                                      SequencerState.IDLE)


def accepted_and_running(now=0.0, stamp=100.0) -> GoalAttempts:
    """A goal sent at `now`, accepted at the sequencer's `stamp` and seen running just after."""
    attempts = GoalAttempts(max_goals=3, answer_within_s=5.0, result_within_s=5.0)
    attempts.answered(attempts.sent(now), True, stamp)
    attempts.on_state(RUNNING, stamp + 0.1, "", now + 0.2)
    return attempts


def test_a_goal_with_no_answer_is_sent_again_and_the_run_ends_after_the_last():
    attempts = GoalAttempts(max_goals=2, answer_within_s=5.0)
    attempts.sent(0.0)
    assert not attempts.check(4.9).send and not attempts.check(4.9).end
    again = attempts.check(5.1)
    assert again.send == "no answer to the run_deployment goal within 5 s"
    attempts.sent(5.1)
    assert attempts.check(10.0) == attempts.check(9.0)  # waiting for the second
    end = attempts.check(10.2)
    assert end.end == "no answer to the run_deployment goal within 5 s; 2 goals sent, the most one run sends"
    assert not end.deployed


def test_an_answer_after_the_goal_was_sent_again_still_counts():
    attempts = GoalAttempts(answer_within_s=5.0)
    first = attempts.sent(0.0)
    attempts.check(5.1)
    attempts.sent(5.1)
    attempts.answered(first, True, 105.0)  # the first arrived late: followed
    assert not attempts.check(11.0).send and not attempts.check(11.0).end


def test_a_restarted_sequencer_in_ready_after_the_run_was_seen_gets_the_goal_again():
    attempts = accepted_and_running()
    attempts.on_state(HOLD, 101.0, "monitor STALE", 1.0)
    assert attempts.check(2.0) == attempts.check(30.0) and not attempts.check(30.0).send  # a hold is its run
    attempts.on_state(READY, 103.0, "", 3.0)  # a new core: the journal's next step
    assert attempts.check(3.0).send == "the sequencer restarted (a new core in READY)"
    attempts.sent(3.0)
    assert not attempts.check(3.5).send  # its answer is awaited
    attempts.answered(2, True, 104.0)
    attempts.on_state(READY, 104.5, "", 4.0)  # the new goal waits for its start: no loss
    assert not attempts.check(4.5).send and not attempts.check(4.5).end
    attempts.on_state(RUNNING, 105.0, "", 5.0)
    attempts.on_state(READY, 106.0, "", 6.0)  # restarted again
    assert attempts.check(6.0).send
    attempts.answered(attempts.sent(6.0), True, 107.0)
    attempts.on_state(RUNNING, 107.5, "", 7.0)
    attempts.on_state(READY, 108.0, "", 8.0)
    assert attempts.check(8.0).end == ("the sequencer restarted (a new core in READY); 3 goals sent, the most one "
                                       "run sends")


def test_states_stamped_before_the_acceptance_or_before_the_run_was_seen_lose_nothing():
    attempts = GoalAttempts()
    attempts.answered(attempts.sent(0.0), True, 100.0)
    attempts.on_state(READY, 99.0, "", 0.1)  # the latched state of before the goal
    attempts.on_state(READY, 100.5, "", 0.6)  # the start waits for every node to be heard
    assert attempts.check(1.0) == attempts.check(60.0) and not attempts.check(60.0).send


def test_a_restart_in_safe_hold_or_idle_ends_the_run_with_its_reason():
    for state, reason in ((SAFE_HOLD, "the journal shows FIRE with no acknowledgement of release: set1_arm0"),
                          (IDLE, "sequence refused")):
        attempts = accepted_and_running()
        attempts.on_state(state, 102.0, reason, 2.0)
        verdict = attempts.check(2.0)
        assert verdict.end == f"the sequencer restarted in {state.name}: {reason}" and not verdict.deployed


def test_an_end_state_with_no_result_ends_the_run_as_it_says():
    attempts = accepted_and_running()
    attempts.on_state(COMPLETE, 110.0, "", 10.0)
    assert not attempts.check(15.0).end  # the result is awaited
    verdict = attempts.check(15.1)
    assert verdict.deployed and verdict.end == "the sequencer reported COMPLETE; its result never came"
    attempts = accepted_and_running()
    attempts.on_state(ABORTED, 110.0, "actuator set1_arm0 answered FIRE with FAILED", 10.0)
    verdict = attempts.check(15.1)
    assert not verdict.deployed and verdict.end == "actuator set1_arm0 answered FIRE with FAILED"


def test_a_result_refusing_a_second_goal_while_one_runs_does_not_end_the_run():
    assert not GoalAttempts.ends_run(RUNNING) and not GoalAttempts.ends_run(HOLD)
    assert GoalAttempts.ends_run(COMPLETE) and GoalAttempts.ends_run(ABORTED)
    assert GoalAttempts.ends_run(READY)  # a start refused (not every node heard): the sequencer's answer


def test_the_sequencer_silent_is_said_once_and_its_length_when_heard_again():
    silence = SequencerSilence(after_s=2.0)
    assert silence.went_silent(100.0) is None  # never heard yet: nothing to lose
    silence.heard(0.0)
    assert silence.heard(0.5) is None
    assert silence.went_silent(2.5) is None
    assert silence.went_silent(2.6) == pytest.approx(2.1)
    assert silence.went_silent(3.0) is None  # said once
    assert silence.heard(6.5) == 6.0
    assert silence.silences == [(0.5, 6.5)]
    assert silence.went_silent(8.0) is None and silence.heard(8.0) is None  # 1.5 s: no silence
