"""The predictor node's level over real DDS: at the level the scene table gives it (the
reference, in flight) it latches the release in that level's time to latch; an unknown level is
refused at start."""
import sys

from lifecycle_harness import bring_up, transition
from deploy_ros.dynamics.levels import level_timing
from deploy_ros.dynamics.scenes import scene_for
from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.model import topics
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.nodes.sequencing_msgs import from_time
from deploy_ros.sequencing import DEFAULT_SEQUENCE, load_sequence


def test_the_scene_table_level_streams_the_release_and_latches_it_on_time(spawn, ros_node):
    from deploy_ros_msgs.msg import SequenceState, StructureConfiguration

    module, scheme = load_structure()
    latch = level_timing(scene_for("predictor").level, module, scheme).duration_s(0)
    spawn([sys.executable, "-m", "deploy_ros.nodes.predictor", "--ros-args", "-p", "rate_hz:=200.0"],
          name="predictor")
    bring_up(ros_node, "predictor")
    received = []
    ros_node.node.create_subscription(StructureConfiguration, topics.EXPECTED_CONFIGURATION.name,
                                      received.append, topic_qos(topics.EXPECTED_CONFIGURATION))
    ros_node.spin_until(lambda: len(received) > 3, timeout=30, what="expected configurations")
    publisher = ros_node.node.create_publisher(SequenceState, topics.SEQUENCE_STATE.name,
                                               topic_qos(topics.SEQUENCE_STATE))
    sequence = load_sequence(DEFAULT_SEQUENCE)  # the predictor's default
    state = SequenceState(state=SequenceState.RUNNING, stage=SequenceState.STAGE_SETTLING, step_index=1,
                          step_count=4, step_id="release_set1", step_kind="release",
                          sequence_checksum=sequence.checksum)
    state.header.stamp = ros_node.node.get_clock().now().to_msg()
    publisher.publish(state)
    ros_node.spin_until(lambda: received[-1].step_index == 1 and received[-1].step_progress == 1.0, timeout=20,
                        what="the first release to latch")
    moving = [m for m in received if m.step_index == 1 and 0 < m.step_progress < 1]
    first_latched = next(m for m in received if m.step_index == 1 and m.step_progress == 1.0)
    assert moving, "no configuration between release and latch"
    # step_progress = elapsed / time to latch on the node's own clock, whatever the load: every
    # moving sample points back to one release instant, and the latch comes after latch time.
    released = [from_time(m.header.stamp) - m.step_progress * latch for m in moving]
    assert max(released) - min(released) < 1e-3
    assert from_time(first_latched.header.stamp) - min(released) >= latch - 1e-3
    inner = [sq for sq in first_latched.squares if sq.square == 1]
    assert all(abs(sq.deployed_size - 1.0) < 1e-9 for sq in inner)


def test_an_unknown_level_is_refused_at_configure(spawn, ros_node):
    child = spawn([sys.executable, "-m", "deploy_ros.nodes.predictor", "--ros-args", "-p", "level:=fast"],
                  name="predictor")
    assert not transition(ros_node, "predictor", "configure")
    child.wait_for_output("configure failed: .*unknown level 'fast'; choose one of nominal-path, one-dof, reference",
                          timeout=10)
