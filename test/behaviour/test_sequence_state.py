"""What the followers of SequenceState (predictor, monitor, mock plant) refuse to act on."""
import math

import pytest

from deploy_ros.mock.structure import StructureFaults
from deploy_ros.model.messages import SequencerState, Stage
from deploy_ros.model.sequence_state import SequenceStateFilter, SequenceStateView


def view(stamp_s=100.0, state=SequencerState.RUNNING, stage=Stage.SETTLING, step_index=1, step_count=4,
         checksum="sha256:abc"):
    return SequenceStateView(stamp_s, int(state), int(stage), step_index, step_count, checksum)


@pytest.mark.parametrize("state, reason", [
    (view(stamp_s=math.inf), "not finite"),
    (view(stamp_s=101.0), "1.000 s in the future"),
    (view(state=12), "unknown state 12"),
    (view(stage=9), "stage 9"),
    (view(step_index=4), "step_index 4 is outside the 4 steps"),
    (view(checksum="sha256:other"), "state of sequence sha256:other, not of sha256:abc"),
])
def test_bad_states_are_refused_with_the_reason(state, reason):
    assert reason in SequenceStateFilter("sha256:abc").check(state, now=100.0)


def test_states_must_come_in_order_and_idle_carries_no_sequence():
    follower = SequenceStateFilter("sha256:abc")
    assert follower.admit(view(99.0), now=100.0) is None
    assert "repeated or out of order" in follower.check(view(99.0), now=100.0)
    assert "repeated or out of order" in follower.check(view(98.0), now=100.0)
    idle = view(99.5, state=SequencerState.IDLE, stage=Stage.NONE, step_index=0, step_count=0, checksum="")
    assert follower.check(idle, now=100.0) is None
    assert SequenceStateFilter().check(view(checksum="sha256:any"), now=100.0) is None


@pytest.mark.parametrize("fault, message", [
    (dict(lagging_arm=4), "lagging_arm"), (dict(snag_arm=-2), "snag_arm"),
    (dict(lag_s=-1.0), "lag_s"), (dict(lag_s=math.inf), "lag_s"), (dict(snag_at_s=math.nan), "snag_at_s"),
])
def test_structure_faults_out_of_range_are_refused(fault, message):
    with pytest.raises(ValueError, match=message):
        StructureFaults(**fault)
