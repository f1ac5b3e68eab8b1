"""Recorder node: every topic of the topic table, as received, into an MCAP file of the run."""
from __future__ import annotations

import functools
import importlib
import os
import socket
import time
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor

from deploy_ros.model import topics
from deploy_ros.model.files import config_path
from deploy_ros.nodes.common import ManagedNode, NodeClock, declare, value
from deploy_ros.nodes.node_main import run_node
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.recording.schema import split_type_name
from deploy_ros.recording.writer import (
    LAUNCH_CONFIG_METADATA, RECORDING_METADATA, RUN_METADATA, SEQUENCE_METADATA, STRUCTURE_METADATA, RunWriter,
    run_file_path)

ROSOUT = topics.Topic(
    "/rosout", "rcl_interfaces/msg/Log", topics.QosSpec("reliable", "transient_local", 100),
    "on log", ("every node",), ("recorder",))
"""The ROS log topic; transient_local so that the last logs of nodes started earlier arrive too."""

DEFAULT_DIRECTORY = "runs"
WAKE_PERIOD_S = 0.2
"""run_node's SIGTERM handler is a Python one, which runs only when the executor wakes: a timer
wakes it even when no message arrives, so SIGTERM closes the file within this period."""
EMBEDDED_FILES = (
    (LAUNCH_CONFIG_METADATA, "config_file", "deploy_ros.yaml", "launch config"),
    (STRUCTURE_METADATA, "structure_file", "prototype_1p7m.yaml", "structure parameter file"),
    (SEQUENCE_METADATA, "sequence_file", "sequence_default.yaml", "sequence file"),
)
"""(metadata record, parameter, default file of the package's config/, what it is)."""


def message_class(type_name: str):
    """The generated Python class of "pkg/msg/Name"; ValueError when it is not installed."""
    package, kind, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ImportError, AttributeError):
        raise ValueError(f"message type {type_name} is not installed (rebuild the interfaces: make setup)") from None


class RecorderNode(ManagedNode):
    """Records raw CDR of every topic of deploy_ros.model.topics.TOPICS with the topic's QoS (and
    /rosout) into an MCAP file; the launch configuration, structure and sequence files are
    embedded as metadata.

    Subscribes: every topic of deploy_ros.model.topics.TOPICS (types and QoS of docs/interfaces.md);
        /rosout (rcl_interfaces/Log) when record_rosout.
    Parameters: run_name (string, "run"); output_path (string, "" = runs/<run_name>-<UTC start>.mcap);
        config_file (string, config/deploy_ros.yaml: the launch configuration); structure_file
        (string, config/prototype_1p7m.yaml); sequence_file (string, config/sequence_default.yaml);
        record_rosout (bool, true); niceness (int, 10: added to the process's nice value, so that
        on a busy CPU the control nodes run first; a starved recorder loses messages, counted in
        the file, rather than slowing the control path).
    Messages are queued to RunWriter's thread, never written in the callback; at shutdown the
    received, dropped (queue full) and lost (DDS) counts per topic are written as metadata.
    """

    def __init__(self):
        super().__init__("recorder")
        declare(self, "niceness", 10, "added to the nice value: the control nodes come first")
        declare(self, "run_name", "run", "names the run in the file name and metadata")
        declare(self, "output_path", "", f"MCAP file; empty = {DEFAULT_DIRECTORY}/<run_name>-<UTC start>.mcap")
        for _, name, default, what in EMBEDDED_FILES:
            declare(self, name, str(config_path(default)), f"{what}, embedded in the recording")
        declare(self, "record_rosout", True, "record /rosout")
        self._writer: RunWriter | None = None
        self._reniced = False

    def configure(self) -> None:
        niceness = value(self, "niceness")
        if isinstance(niceness, bool) or not isinstance(niceness, int) or not 0 <= niceness <= 19:
            raise ValueError(f"parameter niceness = {niceness!r} must be an integer in 0..19")
        started = datetime.now(timezone.utc)
        run_name, output = value(self, "run_name"), value(self, "output_path")
        embedded = {metadata: _file_metadata(name, value(self, name)) for metadata, name, _, _ in EMBEDDED_FILES}
        recorded = topics.TOPICS + ((ROSOUT,) if value(self, "record_rosout") else ())
        path = Path(output) if output else run_file_path(DEFAULT_DIRECTORY, run_name, started)
        classes = {topic.name: message_class(topic.type) for topic in recorded}
        if not self._reniced:  # once per process: a nice value only goes up
            os.nice(niceness)
            self._reniced = True

        self._received: Counter = Counter()
        self._lost: Counter = Counter()
        self._cpu_start = time.process_time()
        self._wall_start = time.monotonic()
        self._writer = RunWriter(path, [(topic.name, topic.type) for topic in recorded])
        self._writer.add_metadata(RUN_METADATA, {
            "run_name": run_name, "start_time_utc": started.isoformat(), "host": socket.gethostname(),
            "ros_domain_id": os.environ.get("ROS_DOMAIN_ID", "0")})
        for name, data in embedded.items():
            self._writer.add_metadata(name, data)
        for topic in recorded:
            self.create_subscription(
                classes[topic.name], topic.name, functools.partial(self._on_message, topic.name),
                topic_qos(topic), raw=True,
                event_callbacks=SubscriptionEventCallbacks(
                    message_lost=functools.partial(self._on_lost, topic.name)))
        NodeClock(self).create_timer(WAKE_PERIOD_S, lambda: None)  # steady: a clock step does not stop it
        self.get_logger().info(f"recording {len(recorded)} topics to {path}")

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        self._received[topic] += 1
        received = info["received_timestamp"]
        self._writer.submit(topic, data, received, info["source_timestamp"] or received,
                            info["publication_sequence_number"] or 0)

    def _on_lost(self, topic: str, status) -> None:
        self._lost[topic] += status.total_count_change

    def release(self) -> None:
        """Write the recorder's statistics, drain the queue and close the file (summary included)."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            cpu_s = time.process_time() - self._cpu_start
            wall_s = time.monotonic() - self._wall_start
            dropped = writer.stats.dropped
            stats = {"duration_s": f"{wall_s:.3f}", "cpu_s": f"{cpu_s:.3f}"}
            for label, counts in (("received", self._received), ("dropped", dropped), ("lost", self._lost)):
                stats.update({f"{label}:{topic}": str(count) for topic, count in sorted(counts.items())})
            writer.add_metadata(RECORDING_METADATA, stats)
            writer.close()
            print(  # after shutdown: the node's logger can no longer publish to /rosout
                f"recorder: closed {writer.path}: {sum(writer.stats.written.values())} messages written, "
                f"{sum(dropped.values())} dropped, {sum(self._lost.values())} lost in DDS; "
                f"CPU {cpu_s:.2f} s over {wall_s:.1f} s ({100 * cpu_s / max(wall_s, 1e-9):.1f} %)", flush=True)


def _file_metadata(parameter: str, path: str) -> dict[str, str]:
    """{"path", "content"} of a text file to embed; ValueError naming the parameter if unreadable."""
    try:
        return {"path": str(Path(path).resolve()), "content": Path(path).read_text(encoding="utf-8")}
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"parameter {parameter}: cannot embed {path!r}: {error}") from None


def main(args=None):
    # The recorder keeps each message's source stamp and sequence number (its MessageInfo), which
    # the events executor of rclpy 7.1 cannot hand to a callback (SystemError): single-threaded.
    run_node(RecorderNode, args, executor_class=SingleThreadedExecutor)


if __name__ == "__main__":
    main()
