"""ConfigurationEncoder writes what rosidl would serialize for the same configuration."""
import math

import numpy as np
import pytest
from deploy_ros_msgs.msg import StructureConfiguration
from rclpy.serialization import deserialize_message, serialize_message

from deploy_ros.model.structure import CHANNELS, ReleaseEnvelope, StructureSample
from deploy_ros.nodes.configuration_msgs import ConfigurationEncoder, decode_configuration, from_message, to_message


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


def test_envelope_is_written_in_place_and_decoded_from_the_bytes():
    encoder = ConfigurationEncoder(4, 3, "release_set1")
    sample = random_sample(np.random.default_rng(1), 4, 3, 100.0, 1)
    encoder.fill(sample, 0.5)
    envelope = ReleaseEnvelope(np.array([99.5, math.nan, 99.75, 99.8]), 0.44, 0.9, 1.8, 3.95, 1.2, 0.03, 1)
    encoder.fill_envelope(envelope)
    raw = encoder.stamped(100.0)
    decoded = deserialize_message(raw, StructureConfiguration)
    assert decoded == to_message(sample, "release_set1", 0.5, envelope)
    measured, progress, read = decode_configuration(raw, 3)
    np.testing.assert_array_equal(measured.values, sample.values)
    np.testing.assert_array_equal(measured.phases, sample.phases)
    assert (measured.stamp_s, measured.step_index, progress) == (100.0, 1, 0.5)
    np.testing.assert_allclose(read.release_stamps_s, envelope.release_stamps_s, atol=1e-6)
    assert (read.latest_start_s, read.latest_latch_s, read.releases_learned) == (0.44, 3.95, 1)


@pytest.mark.parametrize("corrupt, reason", [
    (lambda raw: raw[:100], "message ends"),
    (lambda raw: raw[:-20], "inside squares"),
    (lambda raw: b"\x01\x00" + raw[2:], "not a little-endian CDR"),
])
def test_decoding_refuses_malformed_bytes(corrupt, reason):
    encoder = ConfigurationEncoder(4, 3, "")
    encoder.fill(random_sample(np.random.default_rng(2), 4, 3, 5.0, 0))
    with pytest.raises(ValueError, match=reason):
        decode_configuration(corrupt(encoder.stamped(5.0)), 3)


@pytest.mark.parametrize("spoil, reason", [
    (lambda m: setattr(m.squares[3].key_points[2], "x", math.nan), "non-finite key point"),
    (lambda m: setattr(m.squares[1], "outer_fold_deg", math.inf), "non-finite value"),
    (lambda m: setattr(m.squares[2], "phase", 7), "unknown phase 7"),
    (lambda m: setattr(m.squares[2], "square", 9), "unknown strip"),
    (lambda m: setattr(m.squares[2], "square", m.squares[1].square), "appears twice"),
    (lambda m: m.squares.pop(), "squares has 11 entries"),
])
def test_decoding_refuses_what_from_message_refuses(spoil, reason):
    message = to_message(random_sample(np.random.default_rng(3), 4, 3, 5.0, 0))
    spoil(message)
    with pytest.raises(ValueError, match=reason):
        decode_configuration(serialize_message(message), 3)
