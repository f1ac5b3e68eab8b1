"""Deployment sequencing, pure Python: the sequence file, the sequencer state machine, its journal.

No ROS here: the sequencer node shell translates deploy_ros_msgs messages to and from the
dataclasses of deploy_ros.model.messages and feeds a `SequencerSupervisor` (supervisor.py), which
runs a `SequencerCore` (machine.py); docs/sequencer.md describes both.
"""
from deploy_ros.sequencing.journal import (
    Journal, JournalError, JournalInUse, JournalState, UnconfirmedFire, replay)
from deploy_ros.sequencing.machine import Outputs, SequencerCore
from deploy_ros.sequencing.policy import LivenessPolicy, Reaction, ReactionPolicy
from deploy_ros.sequencing.sequence import (
    DEFAULT_SEQUENCE, Sequence, SequenceError, Step, compute_checksum, load_sequence, load_validated, parse_sequence,
    validate, validated, write_sequence)

__all__ = [
    "Journal", "JournalError", "JournalInUse", "JournalState", "UnconfirmedFire", "replay",
    "LivenessPolicy", "Outputs", "Reaction", "ReactionPolicy", "SequencerCore",
    "DEFAULT_SEQUENCE", "Sequence", "SequenceError", "Step", "compute_checksum", "load_sequence", "load_validated",
    "parse_sequence", "validate", "validated", "write_sequence",
]
