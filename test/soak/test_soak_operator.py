"""The soak's operator over real DDS (no sequencer on its domain): its OperatorClient takes a goal
nobody answers as lost after GOAL_ANSWER_S, so the soak sends it again instead of waiting out the
run; the soak's observation rides on the client's node."""
import time

from deploy_ros.launcher import client
from deploy_ros.soak import runner
from deploy_ros.soak.audit import Observation


def test_a_goal_nobody_answers_is_lost_after_the_answer_time_and_can_be_sent_again(ros_node, monkeypatch):
    monkeypatch.setattr(client, "GOAL_ANSWER_S", 0.5)
    operator = runner._Operator(ros_node.context, Observation(actuator_sets={}, set_order=[]), None, None)
    goals = operator.client
    try:
        assert operator.node is goals.node
        assert goals.goal_over() and not goals.goal_lost()  # no goal yet
        goals.send_goal()
        assert not goals.goal_over() and not goals.goal_lost()  # sent, waiting for its answer
        deadline = time.monotonic() + 5.0
        while not goals.goal_lost() and time.monotonic() < deadline:
            goals.spin()
        assert goals.goal_lost() and not goals.goal_response.done()
        assert time.monotonic() - goals.goal_sent_at > 0.5
        goals.forget_goal()
        assert goals.goal_over() and not goals.goal_lost() and goals.goal_result() is None
    finally:
        operator.close()
