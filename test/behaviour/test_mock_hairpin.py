"""Mock hairpin actuator: ARM/FIRE rules, idempotent FIRE, validation, injected faults."""
import pytest

from deploy_ros.mock.hairpin import HairpinActuatorCore, HairpinConfig, HairpinFaults
from deploy_ros.model.durable import StateFile
from deploy_ros.model.messages import AckResult, ActuatorState, ReleaseAction, ReleaseCommand
from deploy_ros.security.auth import ForgedCommand, sign_command
from deploy_ros.security.keys import SEQUENCER, derive_private_key

KEY = derive_private_key(bytes(range(32)), SEQUENCER)
PUBLIC = KEY.public_key()
WRONG_KEY = derive_private_key(bytes(32), SEQUENCER)
TOKEN = 0xC0FFEE
ARM, FIRE, DISARM = ReleaseAction.ARM, ReleaseAction.FIRE, ReleaseAction.DISARM


class Sender:
    """Plays the sequencer: increasing command ids, one-second expiry, signs when keyed."""

    def __init__(self, key=None):
        self.key = key
        self.command_id = 0

    def send(self, core, action, now, token=TOKEN, **changes):
        self.command_id += 1
        fields = dict(stamp_s=now, expires_s=now + 1.0, actuator_id="hp1_arm0", set_id="set1",
                      step_index=1, action=action, command_id=self.command_id, arm_token=token)
        command = ReleaseCommand(**{**fields, **changes})
        tag = sign_command(self.key, command) if self.key else b""
        return core.handle(command, now, tag)


def actuator(faults=HairpinFaults(), key=None, store=None):
    config = HairpinConfig("hp1_arm0", "set1", arm_window_s=2.0, release_latency_s=0.1)
    return HairpinActuatorCore(config, key=key, faults=faults, store=store)


def results(acks):
    return [ack.result for ack in acks]


def test_arm_then_fire_releases_after_the_latency():
    core, sender = actuator(), Sender()
    assert results(sender.send(core, ARM, 10.0)) == [AckResult.ACCEPTED]
    assert core.state is ActuatorState.ARMED
    assert sender.send(core, FIRE, 10.5) == []
    assert core.state is ActuatorState.FIRING
    assert core.tick(10.59) == []
    [ack] = core.tick(10.6)
    assert (ack.result, ack.action, ack.command_id, ack.reason) == (AckResult.RELEASED, FIRE, 2, "")
    assert core.state is ActuatorState.RELEASED and core.tick(20.0) == []
    status = core.status(20.0)
    assert (status.state, status.last_command_id, status.set_id) == (ActuatorState.RELEASED, 2, "set1")


def test_repeated_fire_after_release_is_already_released_and_does_nothing():
    core, sender = actuator(), Sender()
    sender.send(core, ARM, 0.0), sender.send(core, FIRE, 0.1), core.tick(1.0)
    for action in (FIRE, ARM, DISARM):
        [ack] = sender.send(core, action, 2.0)
        assert ack.result is AckResult.ALREADY_RELEASED and core.state is ActuatorState.RELEASED


def test_fire_without_arm_wrong_token_or_after_window_is_rejected():
    core, sender = actuator(), Sender()
    [ack] = sender.send(core, FIRE, 0.0)
    assert ack.result is AckResult.REJECTED and "not armed" in ack.reason
    sender.send(core, ARM, 1.0)
    [ack] = sender.send(core, FIRE, 1.5, token=TOKEN + 1)
    assert ack.result is AckResult.REJECTED and "arm_token" in ack.reason
    assert core.state is ActuatorState.ARMED
    [ack] = sender.send(core, FIRE, 3.01)
    assert ack.result is AckResult.REJECTED and "expired after 2.0 s" in ack.reason
    assert core.state is ActuatorState.SAFE


def test_disarm_returns_to_safe_and_fire_is_then_refused():
    core, sender = actuator(), Sender()
    sender.send(core, ARM, 0.0)
    assert results(sender.send(core, DISARM, 0.1)) == [AckResult.ACCEPTED]
    [ack] = sender.send(core, FIRE, 0.2)
    assert ack.result is AckResult.REJECTED and "disarmed by command 2" in ack.reason


def test_arm_window_lapses_on_tick():
    core, sender = actuator(), Sender()
    sender.send(core, ARM, 0.0)
    core.tick(2.0)
    assert core.state is ActuatorState.ARMED
    core.tick(2.001)
    assert core.state is ActuatorState.SAFE


def test_zero_arm_token_is_rejected():
    core, sender = actuator(), Sender()
    [ack] = sender.send(core, ARM, 0.0, token=0)
    assert ack.result is AckResult.REJECTED and core.state is ActuatorState.SAFE


def test_commands_for_another_actuator_are_ignored():
    core, sender = actuator(), Sender()
    assert sender.send(core, ARM, 0.0, actuator_id="hp1_arm1") == []
    assert core.state is ActuatorState.SAFE and core.status(0.0).last_command_id == 0


def assert_rejected_and_unchanged(core, acks, reason):
    [ack] = acks
    assert ack.result is AckResult.REJECTED and reason in ack.reason, ack.reason
    assert core.state is ActuatorState.ARMED and core.status(0.0).last_command_id == 1


@pytest.mark.parametrize("changes, reason", [
    (dict(command_id=1), "replayed"),
    (dict(expires_s=0.4), "expired"),
    (dict(stamp_s=1.6, expires_s=2.0), "in the future"),
    (dict(set_id="set2"), "set_id"),
])
def test_invalid_commands_are_rejected_and_change_nothing(changes, reason):
    core, sender = actuator(), Sender()
    sender.send(core, ARM, 0.0)
    acks = sender.send(core, FIRE, 0.5, **changes)
    assert_rejected_and_unchanged(core, acks, reason)


def test_unknown_action_is_rejected():
    core, sender = actuator(), Sender()
    sender.send(core, ARM, 0.0)
    assert_rejected_and_unchanged(core, sender.send(core, 9, 0.5), "unknown action")


def test_out_of_order_command_is_rejected():
    core, sender = actuator(), Sender()
    sender.send(core, ARM, 0.0)
    sender.command_id = 0
    assert_rejected_and_unchanged(core, sender.send(core, FIRE, 0.5), "replayed")


def test_authentication_when_keyed():
    core = actuator(key=PUBLIC)
    with pytest.raises(ForgedCommand, match="unauthenticated"):  # no ack: it would speak for the sequencer
        Sender(key=None).send(core, ARM, 0.0)
    with pytest.raises(ForgedCommand, match="authentication failed"):
        Sender(key=WRONG_KEY).send(core, ARM, 0.0)
    assert core.state is ActuatorState.SAFE and core.status(0.0).last_command_id == 0
    sender = Sender(key=KEY)
    assert results(sender.send(core, ARM, 0.0)) == [AckResult.ACCEPTED]
    assert sender.send(core, FIRE, 0.1) == [] and results(core.tick(1.0)) == [AckResult.RELEASED]


def test_stuck_hairpin_accepts_fire_and_never_releases():
    core, sender = actuator(HairpinFaults(stuck=True)), Sender()
    sender.send(core, ARM, 0.0)
    assert sender.send(core, FIRE, 0.1) == []
    assert core.tick(1e6) == [] and core.state is ActuatorState.FIRING
    [ack] = sender.send(core, DISARM, 1e6)
    assert ack.result is AckResult.REJECTED and "cannot" in ack.reason


def test_late_hairpin_adds_latency():
    core, sender = actuator(HairpinFaults(late_s=1.0)), Sender()
    sender.send(core, ARM, 0.0), sender.send(core, FIRE, 0.0)
    assert core.tick(1.09) == [] and results(core.tick(1.1)) == [AckResult.RELEASED]


def test_nack_rejected_leaves_the_actuator_armed():
    core, sender = actuator(HairpinFaults(nack=AckResult.REJECTED, nack_reason="driver busy")), Sender()
    sender.send(core, ARM, 0.0)
    [ack] = sender.send(core, FIRE, 0.1)
    assert (ack.result, ack.reason) == (AckResult.REJECTED, "driver busy")
    assert core.state is ActuatorState.ARMED and core.status(0.1).last_command_id == 1


def test_nack_failed_puts_the_actuator_in_fault():
    core, sender = actuator(), Sender()
    sender.send(core, ARM, 0.0)
    core.faults = HairpinFaults(nack=AckResult.FAILED, nack_reason="pin did not retract")  # at run time
    [ack] = sender.send(core, FIRE, 0.1)
    assert ack.result is AckResult.FAILED
    status = core.status(0.1)
    assert (status.state, status.fault, status.last_command_id) == (ActuatorState.FAULT, "pin did not retract", 2)
    assert "FAULT" in sender.send(core, ARM, 0.2)[0].reason


def test_handle_reports_a_matured_release_before_its_own_ack():
    core, sender = actuator(), Sender()
    sender.send(core, ARM, 0.0), sender.send(core, FIRE, 0.0)
    assert results(sender.send(core, FIRE, 0.5)) == [AckResult.RELEASED, AckResult.ALREADY_RELEASED]


@pytest.mark.parametrize("faults", [dict(late_s=-1.0), dict(late_s=float("inf")), dict(nack=AckResult.ACCEPTED)])
def test_invalid_faults_are_refused(faults):
    with pytest.raises(ValueError):
        HairpinFaults(**faults)


def test_a_restarted_actuator_refuses_replays_and_stays_released(tmp_path):
    store = StateFile(tmp_path / "hp1_arm0.json")
    core, sender = actuator(key=PUBLIC, store=store), Sender(key=KEY)
    sender.send(core, ARM, 0.0)
    sender.send(core, FIRE, 0.1)
    core.tick(0.2)
    restarted = actuator(key=PUBLIC, store=store)
    assert restarted.state is ActuatorState.RELEASED and restarted.status(0.3).last_command_id == 2
    assert "last command id 2" in restarted.restored
    sender.command_id = 0  # replay the ARM and FIRE captured before the restart
    assert [a.reason for a in sender.send(restarted, ARM, 0.3)] == [
        "replayed or out of order: command_id 1 is not after the last accepted 2"]
    sender.command_id = 2
    [ack] = sender.send(restarted, FIRE, 0.3)
    assert ack.result is AckResult.ALREADY_RELEASED and restarted.status(0.3).last_command_id == 3


def test_a_restart_drops_an_arm_and_completes_a_fire_in_progress(tmp_path):
    armed, sender = actuator(store=StateFile(tmp_path / "a.json")), Sender()
    sender.send(armed, ARM, 0.0)
    restarted = actuator(store=StateFile(tmp_path / "a.json"))
    assert restarted.state is ActuatorState.SAFE
    assert "ARM does not survive a restart" in sender.send(restarted, FIRE, 0.1)[0].reason

    firing, sender = actuator(store=StateFile(tmp_path / "f.json")), Sender()
    sender.send(firing, ARM, 0.0), sender.send(firing, FIRE, 0.0)
    restarted = actuator(store=StateFile(tmp_path / "f.json"))
    [ack] = restarted.tick(0.01)
    assert (ack.result, ack.command_id) == (AckResult.RELEASED, 2) and restarted.state is ActuatorState.RELEASED
    stuck, sender = actuator(HairpinFaults(stuck=True), store=StateFile(tmp_path / "f2.json")), Sender()
    sender.send(stuck, ARM, 0.0), sender.send(stuck, FIRE, 0.0)
    restarted = actuator(HairpinFaults(stuck=True), store=StateFile(tmp_path / "f2.json"))
    assert restarted.tick(10.0) == [] and restarted.state is ActuatorState.FIRING


def test_a_state_file_of_another_actuator_or_damaged_is_refused(tmp_path):
    (tmp_path / "other.json").write_text(
        '{"actuator_id": "hp9", "set_id": "set1", "state": "SAFE", "last_command_id": 0, '
        '"fire_command_id": 0, "fault": ""}')
    with pytest.raises(ValueError, match="of actuator 'hp9'"):
        actuator(store=StateFile(tmp_path / "other.json"))
    (tmp_path / "torn.json").write_text('{"actuator_id": "hp1_ar')
    with pytest.raises(ValueError, match="not valid JSON"):
        actuator(store=StateFile(tmp_path / "torn.json"))


def signed(action, command_id, now, token=TOKEN):
    command = ReleaseCommand(stamp_s=now, expires_s=now + 1.0, actuator_id="hp1_arm0", set_id="set1", step_index=1,
                             action=action, command_id=command_id, arm_token=token)
    return command, sign_command(KEY, command)


def test_a_signed_command_received_twice_is_answered_with_the_first_result_and_acted_on_once():
    core = actuator(key=PUBLIC)
    (arm, arm_tag), (fire, fire_tag) = signed(ARM, 1, 0.0), signed(FIRE, 2, 0.1)
    assert results(core.handle(arm, 0.0, arm_tag)) == results(core.handle(arm, 0.05, arm_tag)) == [AckResult.ACCEPTED]
    # a replay raced ahead of the original, then the original: one release, no REJECTED
    assert core.handle(fire, 0.1, fire_tag) == [] and core.handle(fire, 0.15, fire_tag) == []
    assert core.state is ActuatorState.FIRING
    [released] = core.tick(0.3)
    [again] = core.handle(fire, 0.35, fire_tag)  # a late copy: the FIRE's result
    assert (again.result, again.command_id) == (released.result, 2) == (AckResult.RELEASED, 2)
    assert core.status(0.4).last_command_id == 2


def test_a_copy_that_differs_from_the_last_command_is_still_refused():
    core = actuator(key=PUBLIC)
    command, tag = signed(ARM, 1, 0.0)
    core.handle(command, 0.0, tag)
    forged = ReleaseCommand(**{**vars(command), "arm_token": 7})
    for copy, copy_tag in ((forged, tag), (command, bytes(64)), (command, b"")):
        with pytest.raises(ForgedCommand):
            core.handle(copy, 0.05, copy_tag)
    disarm, disarm_tag = signed(DISARM, 1, 0.0)
    [older] = core.handle(disarm, 0.06, disarm_tag)  # same id, another command
    assert older.result is AckResult.REJECTED and "replayed" in older.reason and core.state is ActuatorState.ARMED
