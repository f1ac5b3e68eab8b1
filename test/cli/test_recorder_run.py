"""A short real run over DDS recorded to MCAP, read back with the standard readers, then reported.

Real processes: predictor, structure_simulator and recorder. This test plays the sequencer, the
actuators and the monitor (a two-release deployment in ~4 s), so the plant deploys and the
predictor follows; the file must hold every message of the reliable topics, the 50 Hz streams,
the ros2msg schemas, the embedded files, and build a report with every chart.
"""
import re
import signal
import sys
import time
from collections import Counter

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from lifecycle_harness import bring_up
from deploy_ros.cli.main import main as deploy_ros_main
from deploy_ros.model import topics
from deploy_ros.model.files import config_path
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.nodes.recorder import ROSOUT, message_class
from deploy_ros.nodes.sequencing_msgs import to_time
from deploy_ros.recording.schema import message_definition
from deploy_ros.recording.writer import (
    LAUNCH_CONFIG_METADATA, RECORDING_METADATA, RUN_METADATA, SEQUENCE_METADATA, STRUCTURE_METADATA)

RELEASE_S = 0.5  # nominal snap of a release in the predictor and the plant, so a step settles in ~1 s
PLAYED = (topics.SEQUENCE_STATE, topics.SEQUENCE_EVENTS, topics.RELEASE_COMMAND,
          topics.ACTUATOR_ACK, topics.ACTUATOR_STATUS, topics.COIL_COMMAND, topics.DIVERGENCE)
SETS = {"set1": [f"set1_arm{a}" for a in range(4)], "set2": [f"set2_arm{a}" for a in range(4)]}
STEPS = (("uncoil", "uncoil", None), ("release_set1", "release", "set1"), ("release_set2", "release", "set2"))
CHARTS = ("chronology", "inner_fold_deg", "outer_fold_deg", "strip_rotation_deg", "deployed_size",
          "structure_at_step_ends")


class Player:
    """Publishes what the sequencer, the hairpin actuators and the monitor would, and counts it."""

    def __init__(self, ros_node):
        self.ros_node = ros_node
        self.node = ros_node.node
        self.publishers = {topic.name: self.node.create_publisher(message_class(topic.type), topic.name,
                                                                  topic_qos(topic)) for topic in PLAYED}
        self.sent = Counter()
        self.codes = []
        self.command_id = 0

    def stamp(self):
        return self.node.get_clock().now().to_msg()

    def publish(self, topic, **fields):
        message = message_class(topic.type)(**fields)
        self.publishers[topic.name].publish(message)
        self.sent[topic.name] += 1
        self.ros_node.executor.spin_once(timeout_sec=0.01)

    def state(self, state, step_index, stage=0, released=()):
        from deploy_ros_msgs.msg import SequenceState
        step_id, kind, _ = STEPS[step_index]
        header = SequenceState().header
        header.stamp = self.stamp()
        self.publish(topics.SEQUENCE_STATE, header=header, state=state, stage=stage, sequence_id="test",
                     step_index=step_index, step_count=len(STEPS), step_id=step_id, step_kind=kind,
                     released_sets=list(released))

    def event(self, code, step_index, actuator_id="", detail=""):
        from deploy_ros_msgs.msg import SequenceEvent
        header = SequenceEvent().header
        header.stamp = self.stamp()
        self.codes.append(code)
        self.publish(topics.SEQUENCE_EVENTS, header=header, severity=0, code=code, step_index=step_index,
                     step_id=STEPS[step_index][0], actuator_id=actuator_id, detail=detail)

    def release(self, step_index, set_id):
        from deploy_ros_msgs.msg import ActuatorAck, ActuatorStatus, ReleaseCommand
        for action, result in ((ReleaseCommand.ARM, ActuatorAck.ACCEPTED), (ReleaseCommand.FIRE, ActuatorAck.RELEASED)):
            for actuator in SETS[set_id]:
                self.command_id += 1
                self.publish(topics.RELEASE_COMMAND, stamp=self.stamp(), actuator_id=actuator, set_id=set_id,
                             step_index=step_index, action=action, command_id=self.command_id, arm_token=7)
                self.publish(topics.ACTUATOR_ACK, stamp=self.stamp(), actuator_id=actuator,
                             command_id=self.command_id, action=action, result=result)
        for actuator in SETS[set_id]:
            self.publish(topics.ACTUATOR_STATUS, stamp=self.stamp(), actuator_id=actuator, set_id=set_id,
                         state=ActuatorStatus.RELEASED, last_command_id=self.command_id)

    def divergence(self, step_index, warn_arm=None):
        from deploy_ros_msgs.msg import DivergenceChannel, DivergenceReport
        header = DivergenceReport().header
        header.stamp = self.stamp()
        channels = [] if warn_arm is None else [DivergenceChannel(
            arm=warn_arm, square=1, channel="inner_fold", detector="threshold", level=DivergenceReport.WARN,
            residual=12.0, statistic=12.0, threshold=10.0, persistence=5)]
        self.publish(topics.DIVERGENCE, header=header, level=DivergenceReport.WARN if channels else 0,
                     step_index=step_index, step_settled=False, channels=channels)

    def heartbeat(self, seconds, step_index, warn_arm=None):
        """The monitor's 10 Hz reports for `seconds`."""
        for _ in range(round(seconds * 10)):
            self.divergence(step_index, warn_arm)
            end = time.monotonic() + 0.1
            self.ros_node.spin_until(lambda: time.monotonic() >= end, timeout=1, what="0.1 s")

    def play(self):
        from deploy_ros_msgs.msg import CoilCommand, SequenceState
        running, settling = SequenceState.RUNNING, SequenceState.STAGE_SETTLING
        self.state(SequenceState.READY, 0)
        self.event("STEP_STARTED", 0)
        self.state(running, 0, SequenceState.STAGE_COMMANDING)
        self.publish(topics.COIL_COMMAND, stamp=self.stamp(), expires=to_time(1e9), command_id=1,
                     step_index=0, action=CoilCommand.UNCOIL, rate_rad_s=0.5, target_extension=1.0)
        self.heartbeat(0.4, 0)
        self.event("SETTLED", 0)
        released = []
        for step_index in (1, 2):
            set_id = STEPS[step_index][2]
            self.event("STEP_STARTED", step_index)
            self.state(running, step_index, SequenceState.STAGE_COMMANDING, released)
            self.release(step_index, set_id)
            released.append(set_id)
            self.state(running, step_index, settling, released)
            self.heartbeat(0.3, step_index, warn_arm=1 if step_index == 1 else None)
            self.heartbeat(0.9, step_index)
            self.event("SETTLED", step_index)
        self.event("COMPLETE", 2)
        self.state(SequenceState.COMPLETE, 2, SequenceState.STAGE_DONE, released)


def wait_matched(ros_node, publisher, topic, timeout=20.0):
    """Until the recorder's subscription (and every other discovered one) matches the publisher."""
    def matched():
        readers = [info.node_name for info in ros_node.node.get_subscriptions_info_by_topic(topic)]
        others = [name for name in readers if name != ros_node.node.get_name()]
        return "recorder" in others and publisher.get_subscription_count() >= len(others)
    ros_node.spin_until(matched, timeout, f"the recorder subscribed to {topic}")


def wait_publishing(ros_node, topic, node_name, timeout=30.0):
    ros_node.spin_until(lambda: node_name in [i.node_name for i in ros_node.node.get_publishers_info_by_topic(topic)],
                        timeout, f"{node_name} publishing {topic}")


def record_run(spawn, ros_node, tmp_path):
    """(path to the MCAP of a played run, the Player, wall-clock ns when the play started)."""
    for name in ("predictor", "structure_simulator"):
        spawn([sys.executable, "-m", f"deploy_ros.nodes.{name}", "--ros-args", "-p",
               f"release_duration_s:={RELEASE_S}"], name=name)
    path = tmp_path / "test-run.mcap"
    recorder = spawn([sys.executable, "-m", "deploy_ros.nodes.recorder", "--ros-args", "-p", "run_name:=test-run",
                      "-p", f"output_path:={path}"], name="recorder")
    player = Player(ros_node)
    bring_up(ros_node, "recorder", "predictor", "structure_simulator")
    recorder.wait_for_output(f"recording {len(topics.TOPICS) + 1} topics to", timeout=30)
    for topic in PLAYED:
        wait_matched(ros_node, player.publishers[topic.name], topic.name)
    wait_publishing(ros_node, topics.EXPECTED_CONFIGURATION.name, "predictor")
    wait_publishing(ros_node, topics.MEASURED_CONFIGURATION.name, "structure_simulator")
    end = time.monotonic() + 0.5  # the recorder matches the two streams
    ros_node.spin_until(lambda: time.monotonic() >= end, timeout=2, what="0.5 s")
    started_ns = time.time_ns()
    player.play()
    end = time.monotonic() + 0.3
    ros_node.spin_until(lambda: time.monotonic() >= end, timeout=2, what="0.3 s")
    recorder.signal_group(signal.SIGINT)
    assert recorder.wait(20) == 0, recorder.output()
    assert re.search(r"recorder: closed .*: \d+ messages written, 0 dropped, 0 lost in DDS", recorder.output())
    return path, player, started_ns


def test_a_recorded_run_reads_back_with_the_standard_reader_and_reports_every_chart(spawn, ros_node, tmp_path):
    path, player, started_ns = record_run(spawn, ros_node, tmp_path)
    check_recording(path, player, started_ns)
    check_report(path, tmp_path / "report")


def check_recording(path, player, started_ns):
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()  # the summary section exists: the file was closed cleanly
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(channels) == {t.name for t in topics.TOPICS + (ROSOUT,)}
        for topic in topics.TOPICS + (ROSOUT,):
            schema = summary.schemas[channels[topic.name].schema_id]
            assert (schema.name, schema.encoding, channels[topic.name].message_encoding) == (
                topic.type, "ros2msg", "cdr")
            assert schema.data.decode() == message_definition(topic.type)
        counts = {c.topic: summary.statistics.channel_message_counts.get(c.id, 0) for c in channels.values()}
        for topic in PLAYED:
            if topic is topics.SEQUENCE_STATE:  # depth 1: a newer state may replace one in flight
                assert 1 <= counts[topic.name] <= player.sent[topic.name]
            else:
                assert counts[topic.name] == player.sent[topic.name], topic.name
        for topic in (topics.EXPECTED_CONFIGURATION, topics.MEASURED_CONFIGURATION):
            assert counts[topic.name] >= 100, (topic.name, counts[topic.name])  # 50 Hz over the ~4 s played

        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metadata[RUN_METADATA]["run_name"] == "test-run"
        for name, file in ((LAUNCH_CONFIG_METADATA, "deploy_ros.yaml"), (STRUCTURE_METADATA, "prototype_1p7m.yaml"),
                           (SEQUENCE_METADATA, "sequence_default.yaml")):
            assert metadata[name]["content"] == config_path(file).read_text(encoding="utf-8")
        assert not [key for key, value in metadata[RECORDING_METADATA].items() if key.startswith("dropped:")]
        assert metadata[RECORDING_METADATA][f"received:{topics.SEQUENCE_EVENTS.name}"] == str(
            player.sent[topics.SEQUENCE_EVENTS.name])

        codes, measured = [], None
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert started_ns - 60e9 < message.publish_time <= message.log_time < time.time_ns()
            if channel.topic == topics.SEQUENCE_EVENTS.name:
                codes.append(decoded.code)
            if channel.topic == topics.MEASURED_CONFIGURATION.name:
                measured = decoded
    assert codes == player.codes
    assert len(measured.squares) == 12 and measured.squares[0].outer_fold_deg == pytest.approx(180, abs=3)


def check_report(path, out):
    assert deploy_ros_main(["report", str(path), "--out", str(out)]) == 0
    page = (out / "index.html").read_text(encoding="utf-8")
    referenced = re.findall(r'<img src="([^"]+)"', page)
    assert sorted(referenced) == sorted(f"{chart}.png" for chart in CHARTS)
    assert sorted(p.name for p in out.glob("*.png")) == sorted(referenced)
    for name in referenced:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Verdict: deployed: sets set1, set2 released" in page
    rows = {row[1]: row for row in re.findall(r"<tr><td[^>]*>(\d+)</td><td>(\w+)</td>(.*?)</tr>", page)}
    assert "settled" in rows["release_set1"][2] and "WARN" in rows["release_set1"][2]
    assert "settled" in rows["release_set2"][2] and "<td>OK</td>" in rows["release_set2"][2]


def test_sigterm_closes_an_idle_recording_into_a_valid_indexed_file(spawn, ros_node, tmp_path):
    path = tmp_path / "idle.mcap"
    recorder = spawn([sys.executable, "-m", "deploy_ros.nodes.recorder", "--ros-args", "-p",
                      f"output_path:={path}", "-p", "record_rosout:=false"], name="recorder")
    bring_up(ros_node, "recorder")
    recorder.wait_for_output(f"recording {len(topics.TOPICS)} topics to", timeout=30)
    stopped = time.monotonic()
    recorder.signal_group(signal.SIGTERM)
    assert recorder.wait(5) == 0, recorder.output()
    assert time.monotonic() - stopped < 2.0
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        assert len(reader.get_summary().channels) == len(topics.TOPICS)
        assert RECORDING_METADATA in {m.name for m in reader.iter_metadata()}
