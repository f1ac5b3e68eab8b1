"""The monitor node's gate on its verdicts, without ROS: a step settled only about the step the
sequencer is in, the sequencer's step only from states it admits, and a level change told once."""
from deploy_ros.model.messages import DivergenceLevel, SequencerState, Stage
from deploy_ros.monitoring.monitor import MonitorVerdict
from deploy_ros.monitoring.settled_gate import SettledGate
from deploy_ros.sequencing.follower import SequenceStateView


def verdict(step_index=1, settled=True, level=DivergenceLevel.OK):
    return MonitorVerdict(stamp_s=10.0, level=level, step_index=step_index, step_settled=settled,
                          measurement_age_s=0.0)


def state(stamp_s, step_index):
    return SequenceStateView(stamp_s, int(SequencerState.RUNNING), int(Stage.SETTLING), step_index, 4, "sha256:a")


def test_settled_only_about_the_sequencers_step_and_as_judged_before_its_first_state():
    gate = SettledGate(future_tolerance_s=0.2)
    assert gate.report(verdict(step_index=1))[0].step_settled  # the sequencer's step not known yet
    assert gate.add_state(state(10.0, 2), 10.0) is None
    gated, _ = gate.report(verdict(step_index=1))
    assert not gated.step_settled and gated.step_index == 1 and gated.level == DivergenceLevel.OK
    assert gate.report(verdict(step_index=2))[0].step_settled
    assert not gate.report(verdict(step_index=2, settled=False))[0].step_settled


def test_a_state_it_refuses_leaves_the_sequencers_step_as_it_was():
    gate = SettledGate(future_tolerance_s=0.2)
    assert gate.add_state(state(10.0, 1), 10.0) is None
    assert "in the future" in gate.add_state(state(11.0, 2), 10.0)
    assert "repeated or out of order" in gate.add_state(state(9.0, 2), 10.0)
    assert gate.sequence_step == 1 and gate.report(verdict(step_index=1))[0].step_settled


def test_a_level_change_is_told_once_and_the_last_report_kept():
    gate = SettledGate(future_tolerance_s=0.2)
    assert gate.reported is None
    changes = [gate.report(verdict(level=level))[1]
               for level in (DivergenceLevel.OK, DivergenceLevel.OK, DivergenceLevel.WARN, DivergenceLevel.WARN,
                             DivergenceLevel.OK)]
    assert changes == [True, False, True, False, True]
    assert gate.reported.level == DivergenceLevel.OK
