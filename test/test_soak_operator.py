"""The soak's operator over real DDS (no sequencer on its domain): a goal nobody answers is taken
as lost after GOAL_ANSWER_S, so the operator sends it again instead of waiting out the run."""
import time

from deploy_ros.soak import runner
from deploy_ros.soak.audit import Observation


def test_a_goal_nobody_answers_is_lost_after_the_answer_time_and_can_be_sent_again(ros_node, monkeypatch):
    monkeypatch.setattr(runner, "GOAL_ANSWER_S", 0.5)
    operator = runner._Operator(ros_node.context, Observation(actuator_sets={}, set_order=[]))
    try:
        assert operator.goal_over() and not operator.goal_lost()  # no goal yet
        operator.send_goal()
        assert not operator.goal_over() and not operator.goal_lost()  # sent, waiting for its answer
        deadline = time.monotonic() + 5.0
        while not operator.goal_lost() and time.monotonic() < deadline:
            operator.spin()
        assert operator.goal_lost() and not operator.goal_response.done()
        assert time.monotonic() - operator.goal_sent_at > 0.5
        operator.forget_goal()
        assert operator.goal_over() and not operator.goal_lost()
    finally:
        operator.executor.shutdown()
        operator.node.destroy_node()
