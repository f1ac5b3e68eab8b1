"""Predictor and structure-simulator nodes over real DDS: rates, shapes, and fault parameters."""
import sys
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

from lifecycle_harness import bring_up
from deploy_ros.model import topics
from deploy_ros.nodes.configuration_msgs import from_message
from deploy_ros.nodes.qos import topic_qos


def spin_for(ros_node, seconds):
    end = time.monotonic() + seconds
    ros_node.spin_until(lambda: time.monotonic() > end, timeout=seconds + 5, what=f"{seconds} s")


@pytest.fixture
def plant_and_predictor(spawn, ros_node):
    for name in ("predictor", "structure_simulator"):
        spawn([sys.executable, "-m", f"deploy_ros.nodes.{name}"], name=name)
    bring_up(ros_node, "predictor", "structure_simulator")


def test_both_stream_the_folded_star_at_their_rate(plant_and_predictor, ros_node):
    from deploy_ros_msgs.msg import StructureConfiguration

    got = {t.name: [] for t in (topics.EXPECTED_CONFIGURATION, topics.MEASURED_CONFIGURATION)}
    for topic in (topics.EXPECTED_CONFIGURATION, topics.MEASURED_CONFIGURATION):
        ros_node.node.create_subscription(StructureConfiguration, topic.name,
                                          lambda m, n=topic.name: got[n].append(m), topic_qos(topic))
    ros_node.spin_until(lambda: all(len(v) > 5 for v in got.values()), timeout=30, what="both streams")
    start = {k: len(v) for k, v in got.items()}
    spin_for(ros_node, 2.0)
    for name, received in got.items():
        # The rate a node streams at is the period between its own stamps, not when this process
        # took its messages; a loaded machine stalling every process at once shows as a few long
        # intervals (a late tick is not made up), which the median passes over.
        stamps = np.array([from_message(m, 3).stamp_s for m in received[start[name]:]])
        intervals = np.diff(stamps)
        assert len(intervals) > 20 and (intervals > 0).all(), (name, intervals)
        assert abs(np.median(intervals) - 1 / 50.0) < 0.1 / 50.0, \
            (name, np.median(intervals), intervals.max())  # the nodes' default rate_hz, 50
        sample = from_message(received[-1], 3)
        assert np.allclose(sample.channel("outer_fold_deg"), 135.0, atol=2.0)  # star: fold held at 135 deg
        assert np.allclose(sample.channel("strip_rotation_deg"), 90.0, atol=2.0)


def test_dropout_fault_stops_measurements_and_clearing_it_resumes(plant_and_predictor, ros_node):
    from deploy_ros_msgs.msg import StructureConfiguration

    received = []
    ros_node.node.create_subscription(StructureConfiguration, topics.MEASURED_CONFIGURATION.name,
                                      lambda m: received.append(time.monotonic()),
                                      topic_qos(topics.MEASURED_CONFIGURATION))
    ros_node.spin_until(lambda: len(received) > 5, timeout=30, what="measurements")
    client = ros_node.node.create_client(SetParameters, "/structure_simulator/set_parameters")

    def set_dropout(value):
        request = SetParameters.Request(parameters=[Parameter(
            name="fault_dropout", value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value))])
        assert ros_node.wait_future(client.call_async(request), timeout=10, what="set_parameters").results[0].successful

    set_dropout(True)
    spin_for(ros_node, 0.3)  # let samples already in flight arrive
    count = len(received)
    spin_for(ros_node, 1.0)
    assert len(received) == count
    set_dropout(False)
    ros_node.spin_until(lambda: len(received) > count + 10, timeout=10, what="measurements again")
