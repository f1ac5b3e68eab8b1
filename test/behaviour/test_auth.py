"""Signed commands (the sequencer's Ed25519 signature of the canonical bytes) and the command gate."""
import dataclasses

import pytest

from deploy_ros.model.messages import CoilAction, CoilCommand, ReleaseAction, ReleaseCommand
from deploy_ros.security.auth import COMMAND_LAYOUTS, CommandGate, canonical_bytes, sign_command, verify_command
from deploy_ros.security.keys import SEQUENCER, derive_private_key

MASTER = bytes(range(32))
KEY = derive_private_key(MASTER, SEQUENCER)
PUBLIC = KEY.public_key()
OTHER = derive_private_key(MASTER, "set1_arm0")


def release(**changes):
    fields = dict(stamp_s=100.0, expires_s=101.0, actuator_id="hp1_arm0", set_id="set1",
                  step_index=1, action=ReleaseAction.FIRE, command_id=7, arm_token=12345)
    return ReleaseCommand(**{**fields, **changes})


def coil(**changes):
    fields = dict(stamp_s=100.0, expires_s=101.0, command_id=3, step_index=0,
                  action=CoilAction.UNCOIL, rate_rad_s=0.5, target_extension=1.0)
    return CoilCommand(**{**fields, **changes})


@pytest.mark.parametrize("command_type", [ReleaseCommand, CoilCommand])
def test_layout_covers_every_field_in_message_order(command_type):
    _, layout = COMMAND_LAYOUTS[command_type]
    assert [name for name, _ in layout] == [field.name for field in dataclasses.fields(command_type)]


def test_signature_verifies_and_any_field_change_breaks_it():
    command = release()
    tag = sign_command(KEY, command)
    assert len(tag) == 64 and verify_command(PUBLIC, command, tag)
    assert verify_command(PUBLIC, command, list(tag))  # rclpy gives uint8[] as a sequence of ints
    changes = dict(stamp_s=100.000000001, expires_s=102.0, actuator_id="hp1_arm1", set_id="set2",
                   step_index=2, action=ReleaseAction.ARM, command_id=8, arm_token=12346)
    for name, value in changes.items():
        assert not verify_command(PUBLIC, release(**{name: value}), tag), name
    assert not verify_command(PUBLIC, command, sign_command(OTHER, command))  # an actuator's key signs nothing
    assert not verify_command(PUBLIC, command, tag[:-1])


def test_field_boundaries_are_unambiguous():
    assert canonical_bytes(release(actuator_id="ab", set_id="c")) != canonical_bytes(release(actuator_id="a", set_id="bc"))


def test_release_and_coil_commands_never_share_bytes():
    assert canonical_bytes(release()).split(b"\0")[0] != canonical_bytes(coil()).split(b"\0")[0]


def test_unencodable_fields_raise():
    with pytest.raises(ValueError, match="uint64"):
        canonical_bytes(release(command_id=-1))
    with pytest.raises(ValueError, match="not finite"):
        canonical_bytes(coil(rate_rad_s=float("nan")))


def test_gate_rejects_and_changes_nothing():
    gate = CommandGate(PUBLIC, future_tolerance_s=0.5)
    good = release()
    cases = {
        "unauthenticated": (good, b""),
        "authentication failed": (good, bytes(64)),
        "not the sequencer's": (good, sign_command(OTHER, good)),
        "expired": (release(expires_s=99.0), None),
        "in the future": (release(stamp_s=100.6, expires_s=102.0), None),
        "not finite": (release(stamp_s=float("nan")), b"x" * 32),
        "malformed": (release(arm_token=2**64), b"x" * 32),
        "valid for -0.200 s": (release(stamp_s=100.4, expires_s=100.2), None),
        "valid for 3600.000 s": (release(stamp_s=99.0, expires_s=3699.0), None),
    }
    for expected_reason, (command, tag) in cases.items():
        tag = sign_command(KEY, command) if tag is None else tag
        reason = gate.check(command, tag, now=100.0)
        assert reason is not None and expected_reason in reason
    assert gate.last_command_id == 0
    assert gate.check(good, sign_command(KEY, good), now=100.0) is None
    gate.admit(good)
    for command_id in (good.command_id, good.command_id - 1):
        replay = release(command_id=command_id)
        assert "replayed" in gate.check(replay, sign_command(KEY, replay), now=100.0)


def test_gate_restored_counter_refuses_what_came_before_a_restart():
    gate = CommandGate(PUBLIC, last_command_id=41)
    for command_id, admitted in ((41, False), (40, False), (42, True)):
        command = release(command_id=command_id)
        assert (gate.check(command, sign_command(KEY, command), now=100.0) is None) is admitted


def test_gate_without_key_ignores_tags():
    assert CommandGate(None).check(release(), b"", now=100.0) is None

