"""ConfigurationEncoder writes what rosidl would serialize for the same configuration."""
import math

import numpy as np
import pytest
from deploy_ros_msgs.msg import StructureConfiguration
from rclpy.serialization import deserialize_message, serialize_message

from deploy_ros.configuration import CHANNELS, StructureSample
from deploy_ros.nodes.convert import ConfigurationEncoder, from_message, to_message


def random_sample(rng, arms, n, stamp_s, step_index):
    return StructureSample(stamp_s, step_index, rng.normal(size=(len(CHANNELS), arms, n)) * 100,
                           rng.integers(0, 4, size=(arms, n)).astype(np.uint8), rng.normal(size=(arms, n, 8, 3)))


@pytest.mark.parametrize("arms, n, step_id", [(4, 3, "release_set1"), (4, 1, ""), (2, 5, "tension")])
def test_encoded_bytes_are_rosidl_serialization(arms, n, step_id):
    rng = np.random.default_rng(n)
    encoder = ConfigurationEncoder(arms, n, step_id)
    for stamp_s, step_index, progress in ((1765000000.123456789, 2, 0.25), (0.5, 0, math.nan), (42.0, 7, 1.0)):
        sample = random_sample(rng, arms, n, stamp_s, step_index)
        encoder.fill(sample, progress)
        decoded = deserialize_message(encoder.stamped(stamp_s), StructureConfiguration)
        expected = to_message(sample, step_id, progress)
        assert math.isnan(decoded.step_progress) if math.isnan(progress) else decoded.step_progress == progress
        decoded.step_progress = expected.step_progress = 0.0  # NaN is not equal to itself
        assert decoded == expected
        assert len(encoder.stamped(stamp_s)) == len(serialize_message(expected))


def test_restamping_changes_only_the_stamp():
    rng = np.random.default_rng(0)
    encoder = ConfigurationEncoder(4, 3, "release_set2")
    sample = random_sample(rng, 4, 3, 10.0, 3)
    encoder.fill(sample, 0.5)
    encoder.stamped(10.0)
    message = deserialize_message(encoder.stamped(20.000000001), StructureConfiguration)
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (20, 1)
    decoded = from_message(message, 3)
    np.testing.assert_array_equal(decoded.values, sample.values)
    np.testing.assert_array_equal(decoded.points, sample.points)
    np.testing.assert_array_equal(decoded.phases, sample.phases)
    assert message.step_id == "release_set2" and message.step_index == 3 and message.step_progress == 0.5
