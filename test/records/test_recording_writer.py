"""RunWriter without ROS: a valid indexed ros2 MCAP, metadata, drops counted, no overwrite."""
import threading
from datetime import datetime, timedelta, timezone

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from deploy_ros.recording.writer import RunWriter, run_file_path

TOPICS = [("/a", "std_msgs/msg/String"), ("/b", "std_msgs/msg/String")]


def cdr(text):
    return serialize_message(String(data=text))


def test_messages_and_metadata_read_back_with_the_standard_reader(tmp_path):
    path = tmp_path / "run.mcap"
    writer = RunWriter(path, TOPICS)
    writer.add_metadata("deploy_ros.run", {"run_name": "t", "count": 3})
    for i in range(3):
        assert writer.submit("/a", cdr(f"a{i}"), log_time_ns=1000 + i, publish_time_ns=900 + i, sequence=i)
    writer.submit("/b", cdr("b"), 2000, 1990)
    stats = writer.close()
    assert stats.written == {"/a": 3, "/b": 1} and not stats.dropped

    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {s.name: s.encoding for s in summary.schemas.values()} == {"std_msgs/msg/String": "ros2msg"}
        assert {c.topic: c.message_encoding for c in summary.channels.values()} == {"/a": "cdr", "/b": "cdr"}
        assert summary.statistics.message_count == 4
        assert [(m.name, m.metadata) for m in reader.iter_metadata()] == [
            ("deploy_ros.run", {"run_name": "t", "count": "3"})]
        messages = [(channel.topic, decoded.data, message.log_time, message.publish_time, message.sequence)
                    for _, channel, message, decoded in reader.iter_decoded_messages()]
    assert messages == [("/a", "a0", 1000, 900, 0), ("/a", "a1", 1001, 901, 1), ("/a", "a2", 1002, 902, 2),
                        ("/b", "b", 2000, 1990, 0)]


def test_a_full_queue_drops_and_counts_instead_of_waiting(tmp_path):
    writer = RunWriter(tmp_path / "run.mcap", TOPICS, queue_size=2)
    disk_stalled = threading.Event()
    write_message = writer._writer.add_message
    writer._writer.add_message = lambda *args: (disk_stalled.wait(10), write_message(*args))
    accepted = [writer.submit("/a", cdr(str(i)), i + 1, i + 1) for i in range(10)]
    disk_stalled.set()
    stats = writer.close()
    assert not all(accepted)
    assert stats.written["/a"] == accepted.count(True) and stats.dropped["/a"] == accepted.count(False)


def test_a_write_error_stops_writing_counts_the_rest_and_is_raised_at_close(tmp_path):
    writer = RunWriter(tmp_path / "run.mcap", TOPICS)

    def disk_full(*args):
        raise OSError(28, "No space left on device")

    writer._writer.add_message = disk_full
    writer.submit("/a", cdr("x"), 1, 1)
    with pytest.raises(OSError, match="No space left"):
        writer.close()
    assert writer.stats.dropped["/a"] == 1


def test_an_existing_file_is_never_overwritten(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(b"earlier run")
    with pytest.raises(FileExistsError):
        RunWriter(path, TOPICS)
    assert path.read_bytes() == b"earlier run"


def test_run_file_name_has_the_run_and_its_utc_start():
    start = datetime(2026, 3, 4, 15, 6, 7, tzinfo=timezone(timedelta(hours=2)))
    assert str(run_file_path("runs", "trial-3", start)) == "runs/trial-3-20260304T130607Z.mcap"


@pytest.mark.parametrize("name", ["", "../x", "a b", "-x", "a/b"])
def test_unsafe_run_names_are_refused(name):
    with pytest.raises(ValueError, match="run name"):
        run_file_path("runs", name, datetime.now(timezone.utc))
