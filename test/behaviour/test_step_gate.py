"""The monitor node's gate on the sequencer's step, without ROS: the sequencer's step at a stamp
from the states it admits, a step settled only about the step the sequencer is in, and a level
change told once."""
from deploy_ros.model.messages import DivergenceLevel, SequencerState, Stage
from deploy_ros.model.sequence_state import SequenceStateView
from deploy_ros.monitoring.monitor import MonitorVerdict
from deploy_ros.monitoring.step_gate import StepGate


def gate():
    return StepGate(future_tolerance_s=0.2, history_s=2.0)


def verdict(step_index=1, settled=True, level=DivergenceLevel.OK):
    return MonitorVerdict(stamp_s=10.0, level=level, step_index=step_index, step_settled=settled,
                          measurement_age_s=0.0)


def state(stamp_s, step_index):
    return SequenceStateView(stamp_s, int(SequencerState.RUNNING), int(Stage.SETTLING), step_index, 4, "sha256:a")


def test_the_sequencers_step_at_a_stamp_is_that_of_its_newest_state_at_or_before_it():
    steps = gate()
    assert steps.step_at(10.0) is None and steps.sequence_step is None  # nothing heard: judged as given
    for stamp, step in ((10.0, 1), (10.5, 1), (11.0, 2)):
        assert steps.add_state(state(stamp, step), stamp) is None
    assert [steps.step_at(t) for t in (9.9, 10.0, 10.99, 11.0, 15.0)] == [None, 1, 1, 2, 2]
    assert steps.add_state(state(14.0, 3), 14.0) is None  # step 1 is more than history_s back: forgotten
    assert [steps.step_at(t) for t in (10.5, 11.5, 14.0)] == [None, 2, 3] and steps.sequence_step == 3


def test_settled_only_about_the_sequencers_step_and_as_judged_before_its_first_state():
    steps = gate()
    assert steps.report(verdict(step_index=1))[0].step_settled  # the sequencer's step not known yet
    assert steps.add_state(state(10.0, 2), 10.0) is None
    gated, _ = steps.report(verdict(step_index=1))
    assert not gated.step_settled and gated.step_index == 1 and gated.level == DivergenceLevel.OK
    assert steps.report(verdict(step_index=2))[0].step_settled
    assert not steps.report(verdict(step_index=2, settled=False))[0].step_settled


def test_a_state_it_refuses_leaves_the_sequencers_step_as_it_was():
    steps = gate()
    assert steps.add_state(state(10.0, 1), 10.0) is None
    assert "in the future" in steps.add_state(state(11.0, 2), 10.0)
    assert "repeated or out of order" in steps.add_state(state(9.0, 2), 10.0)
    assert steps.sequence_step == 1 and steps.step_at(20.0) == 1 and steps.report(verdict(step_index=1))[0].step_settled


def test_a_level_change_is_told_once_and_the_last_report_kept():
    steps = gate()
    assert steps.reported is None
    changes = [steps.report(verdict(level=level))[1]
               for level in (DivergenceLevel.OK, DivergenceLevel.OK, DivergenceLevel.WARN, DivergenceLevel.WARN,
                             DivergenceLevel.OK)]
    assert changes == [True, False, True, False, True]
    assert steps.reported.level == DivergenceLevel.OK
