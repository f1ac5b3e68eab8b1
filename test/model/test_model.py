"""The bottom layer: every enum of deploy_ros.model equals the constants of its msg_defs/ file
(names and values, both ways), and float seconds cross to message nanoseconds exactly."""
import random
import re
from pathlib import Path

import pytest

from deploy_ros.model.messages import (
    AckResult, ActuatorState, CoilAction, CoilStatus, DivergenceLevel, ReleaseAction, SequencerState, Severity, Stage)
from deploy_ros.model.structure import DEPLOYED, FOLDED, FULL, PARTIAL
from deploy_ros.model.timebase import from_sec_nanosec, sec_nanosec

MSG_DEFS = Path(__file__).resolve().parents[2] / "msg_defs"

CONSTANT_GROUPS = {
    ("msg/SequenceState.msg", ""): SequencerState,
    ("msg/SequenceState.msg", "STAGE_"): Stage,
    ("msg/ReleaseCommand.msg", ""): ReleaseAction,
    ("msg/ActuatorAck.msg", ""): AckResult,
    ("msg/ActuatorStatus.msg", ""): ActuatorState,
    ("msg/CoilCommand.msg", ""): CoilAction,
    ("msg/CoilState.msg", ""): CoilStatus,
    ("msg/DivergenceReport.msg", ""): DivergenceLevel,
    ("msg/SequenceEvent.msg", ""): Severity,
    ("msg/SquareConfiguration.msg", ""): {"FOLDED": FOLDED, "PARTIAL": PARTIAL, "FULL": FULL, "DEPLOYED": DEPLOYED},
}
"""(interface file, constant name prefix) -> the model's definition of those constants."""

_CONSTANT = re.compile(r"^\s*u?int\d+\s+([A-Z][A-Z0-9_]*)\s*=\s*(-?\d+)", re.MULTILINE)


def file_constants() -> dict[tuple[str, str], dict[str, int]]:
    """The integer constants of every .msg/.srv/.action file, grouped as CONSTANT_GROUPS: each
    under the longest prefix listed for its file (prefix stripped), else under ("file", "")."""
    groups: dict[tuple[str, str], dict[str, int]] = {}
    for path in sorted(MSG_DEFS.glob("*/*.*")):
        if path.suffix not in (".msg", ".srv", ".action"):
            continue
        name = path.relative_to(MSG_DEFS).as_posix()
        prefixes = sorted((p for f, p in CONSTANT_GROUPS if f == name), key=len, reverse=True) or [""]
        for constant, value in _CONSTANT.findall(path.read_text()):
            prefix = next(p for p in prefixes + [""] if constant.startswith(p))
            groups.setdefault((name, prefix), {})[constant[len(prefix):]] = int(value)
    return groups


def test_every_interface_constant_group_has_one_model_definition():
    assert sorted(file_constants()) == sorted(CONSTANT_GROUPS)


@pytest.mark.parametrize("group", sorted(CONSTANT_GROUPS), ids=lambda g: g[0] + (f":{g[1]}*" if g[1] else ""))
def test_model_enum_equals_the_interface_constants(group):
    definition = CONSTANT_GROUPS[group]
    model = {member.name: member.value for member in definition} if isinstance(definition, type) else definition
    assert model == file_constants()[group]


def test_time_round_trip_through_message_integers_is_exact():
    rng = random.Random(4)
    samples = [0.0, 1e-9, 0.1, 1.7e9 + 0.123456789, 2.0**31 - 1e-3]
    samples += [rng.uniform(0, 10) for _ in range(2000)] + [rng.uniform(1.6e9, 1.8e9) for _ in range(2000)]
    for seconds in samples:
        sec, nanosec = sec_nanosec(seconds)
        assert 0 <= nanosec < 10**9
        assert sec_nanosec(from_sec_nanosec(sec, nanosec)) == (sec, nanosec)
