"""Mock coil mechanism: uncoiling under the acceleration limit, brake, tensioning, jam, validation."""
import math

import pytest

from deploy_ros.mock import coil as coil_module
from deploy_ros.mock.coil import CoilConfig, CoilMechanismCore
from deploy_ros.model.durable import StateFile
from deploy_ros.model.messages import CoilAction, CoilCommand, CoilStatus
from deploy_ros.security.auth import sign_command
from deploy_ros.security.keys import SEQUENCER, derive_private_key

KEY = derive_private_key(bytes(range(32)), SEQUENCER)
PUBLIC = KEY.public_key()
CONFIG = CoilConfig(drum_radius_m=0.1, arm_length_m=1.0, max_rate_rad_s=2.0, max_accel_rad_s2=1.0,
                    max_cord_tension_n=4.0, tension_rate_n_s=2.0)
DT = 0.01


class Sender:
    def __init__(self, key=None):
        self.key = key
        self.command_id = 0

    def send(self, core, action, now, **fields):
        self.command_id += 1
        command = CoilCommand(**{**dict(stamp_s=now, expires_s=now + 1.0, command_id=self.command_id,
                                        step_index=0, action=action), **fields})
        return core.handle(command, now, sign_command(self.key, command) if self.key else b"")


def run(core, start, stop):
    """States stepped every DT from start to stop."""
    return [core.step(start + DT * i) for i in range(1, round((stop - start) / DT) + 1)]


def test_geometry_maps_the_total_drum_angle_to_full_extension():
    assert CONFIG.full_extension_angle_rad == pytest.approx(10.0)


def test_uncoils_to_full_extension_within_the_acceleration_limit_then_brakes():
    core, sender = CoilMechanismCore(CONFIG), Sender()
    initial = core.step(0.0)
    assert (initial.state, initial.brake_engaged, initial.extension) == (CoilStatus.IDLE, True, 0.0)
    assert sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=1.0, target_extension=1.0) is None
    states = run(core, 0.0, 15.0)
    moving = [s for s in states if s.state is CoilStatus.UNCOILING]
    assert all(not s.brake_engaged and s.rate_rad_s <= 1.0 for s in moving)
    rates = [0.0] + [s.rate_rad_s for s in states]
    assert max(abs(b - a) for a, b in zip(rates, rates[1:])) <= CONFIG.max_accel_rad_s2 * DT + 1e-12
    assert max(rates) == pytest.approx(1.0)
    final = states[-1]
    assert (final.state, final.extension, final.rate_rad_s, final.brake_engaged) == (CoilStatus.EXTENDED, 1.0, 0.0, True)
    assert final.drum_angle_rad == pytest.approx(10.0) and final.last_command_id == 1
    # 1 s ramp up and 1 s ramp down (0.5 rad each), 9 rad at 1 rad/s in between: 11 s
    assert next(s.stamp_s for s in states if s.state is CoilStatus.EXTENDED) == pytest.approx(11.0)


def test_partial_uncoil_stops_at_the_target_with_the_brake_on():
    core, sender = CoilMechanismCore(CONFIG), Sender()
    sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=2.0, target_extension=0.4)
    final = run(core, 0.0, 10.0)[-1]
    assert (final.state, final.extension, final.brake_engaged) == (CoilStatus.STOPPED, pytest.approx(0.4), True)


def test_stop_decelerates_then_brakes_and_uncoil_resumes():
    core, sender = CoilMechanismCore(CONFIG), Sender()
    sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=1.0, target_extension=1.0)
    run(core, 0.0, 2.0)
    assert sender.send(core, CoilAction.STOP, 2.0) is None
    states = run(core, 2.0, 3.5)
    assert states[0].state is CoilStatus.UNCOILING and states[0].rate_rad_s == pytest.approx(0.99)
    assert (states[-1].state, states[-1].rate_rad_s, states[-1].brake_engaged) == (CoilStatus.STOPPED, 0.0, True)
    assert sender.send(core, CoilAction.UNCOIL, 3.5, rate_rad_s=1.0, target_extension=1.0) is None
    assert run(core, 3.5, 20.0)[-1].state is CoilStatus.EXTENDED


def test_cord_tension_ramps_to_the_set_point_only_when_extended():
    core, sender = CoilMechanismCore(CONFIG), Sender()
    assert "fully extended" in sender.send(core, CoilAction.TENSION_CORDS, 0.0, tension_n=3.0)
    sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=2.0, target_extension=1.0)
    run(core, 0.0, 12.0)
    assert "within (0, 4.0]" in sender.send(core, CoilAction.TENSION_CORDS, 12.0, tension_n=5.0)
    assert sender.send(core, CoilAction.TENSION_CORDS, 12.0, tension_n=3.0) is None
    assert core.step(13.0).state is CoilStatus.TENSIONING and core.step(13.0).cord_tension_n == pytest.approx(2.0)
    final = core.step(13.5)
    assert (final.state, final.cord_tension_n, final.brake_engaged) == (CoilStatus.TENSIONED, 3.0, True)
    assert "tensioned" in sender.send(core, CoilAction.UNCOIL, 14.0, rate_rad_s=1.0, target_extension=1.0)


def test_injected_jam_stops_the_drum_at_that_extension():
    core, sender = CoilMechanismCore(CONFIG, jam_at_extension=0.3), Sender()
    sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=1.0, target_extension=1.0)
    final = run(core, 0.0, 15.0)[-1]
    assert (final.state, final.rate_rad_s, final.brake_engaged) == (CoilStatus.JAMMED, 0.0, True)
    assert final.extension == pytest.approx(0.3) and "jammed at extension 0.300" in final.fault
    assert "jammed" in sender.send(core, CoilAction.UNCOIL, 15.0, rate_rad_s=1.0, target_extension=1.0)
    assert sender.send(core, CoilAction.STOP, 15.0) is None
    assert core.step(16.0).state is CoilStatus.JAMMED


def test_jam_can_be_injected_at_run_time():
    core, sender = CoilMechanismCore(CONFIG), Sender()
    sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=1.0, target_extension=1.0)
    run(core, 0.0, 3.0)
    core.jam_at_extension = 0.5
    assert run(core, 3.0, 15.0)[-1].extension == pytest.approx(0.5)
    with pytest.raises(ValueError):
        core.jam_at_extension = 1.5


@pytest.mark.parametrize("fields, reason", [
    (dict(rate_rad_s=0.0, target_extension=1.0), "rate_rad_s"),
    (dict(rate_rad_s=3.0, target_extension=1.0), "rate_rad_s"),
    (dict(rate_rad_s=math.nan, target_extension=1.0), "rate_rad_s"),
    (dict(rate_rad_s=1.0, target_extension=1.5), "target_extension"),
    (dict(rate_rad_s=1.0, target_extension=math.inf), "target_extension"),
    (dict(rate_rad_s=1.0, target_extension=0.1), "recoiling"),
    (dict(rate_rad_s=1.0, target_extension=1.0, expires_s=0.5), "expired"),
    (dict(rate_rad_s=1.0, target_extension=1.0, stamp_s=5.0, expires_s=6.0), "in the future"),
    (dict(rate_rad_s=1.0, target_extension=1.0, command_id=1), "replayed"),
    (dict(rate_rad_s=1.0, target_extension=1.0, action=9), "unknown action"),
])
def test_invalid_commands_are_rejected_and_change_nothing(fields, reason):
    core, sender = CoilMechanismCore(CONFIG), Sender()
    sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=2.0, target_extension=0.2)
    before = run(core, 0.0, 4.0)[-1]
    action = fields.pop("action", CoilAction.UNCOIL)
    rejected_id = fields.get("command_id", sender.command_id + 1)
    rejected = sender.send(core, action, 4.0, **fields)
    assert rejected is not None and reason in rejected
    after = core.step(4.0)
    assert after.last_rejected_command_id == rejected_id
    assert (after.state, after.extension, after.last_command_id) == (before.state, before.extension, 1)


def test_authentication_when_keyed():
    core = CoilMechanismCore(CONFIG, key=PUBLIC)
    assert "unauthenticated" in Sender().send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=1.0, target_extension=1.0)
    assert core.step(1.0).state is CoilStatus.IDLE
    assert Sender(KEY).send(core, CoilAction.UNCOIL, 1.0, rate_rad_s=1.0, target_extension=1.0) is None


def test_release_brake_only_at_rest():
    core, sender = CoilMechanismCore(CONFIG), Sender()
    assert sender.send(core, CoilAction.RELEASE_BRAKE, 0.0) is None and not core.step(0.0).brake_engaged
    sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=1.0, target_extension=1.0)
    core.step(1.0)
    assert "moving" in sender.send(core, CoilAction.RELEASE_BRAKE, 1.0)


def test_time_going_backwards_moves_nothing():
    core, sender = CoilMechanismCore(CONFIG), Sender()
    sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=1.0, target_extension=1.0)
    angle = core.step(3.0).drum_angle_rad
    assert core.step(1.0).drum_angle_rad == angle


def test_a_restarted_mechanism_comes_back_stopped_where_it_was_and_refuses_replays(tmp_path):
    store = StateFile(tmp_path / "coil.json")
    core, sender = CoilMechanismCore(CONFIG, store=store), Sender()
    assert sender.send(core, CoilAction.UNCOIL, 0.0, rate_rad_s=2.0, target_extension=1.0) is None
    states = run(core, 0.0, 3.0)
    saved_extension = max(s.extension for s in states[:-round(coil_module.SAVE_PERIOD_S / DT)])
    restarted = CoilMechanismCore(CONFIG, store=store)
    after = restarted.step(3.0)
    assert "UNCOILING -> STOPPED" in restarted.restored
    assert after.state == CoilStatus.STOPPED and after.brake_engaged and after.rate_rad_s == 0.0
    assert saved_extension <= after.extension <= states[-1].extension and after.last_command_id == 1
    sender.command_id = 0
    assert "replayed" in sender.send(restarted, CoilAction.UNCOIL, 3.1, rate_rad_s=2.0, target_extension=1.0)
    assert sender.send(restarted, CoilAction.UNCOIL, 3.1, rate_rad_s=2.0, target_extension=1.0) is None
    assert run(restarted, 3.1, 12.0)[-1].state == CoilStatus.EXTENDED


def test_a_damaged_coil_state_file_is_refused(tmp_path):
    (tmp_path / "coil.json").write_text('{"status": "UNCOILING", "angle": -1}')
    with pytest.raises(ValueError, match="malformed"):
        CoilMechanismCore(CONFIG, store=StateFile(tmp_path / "coil.json"))


def test_a_signed_command_received_twice_is_accepted_once_and_a_different_copy_refused():
    core = CoilMechanismCore(CONFIG, key=PUBLIC)
    command = CoilCommand(stamp_s=0.0, expires_s=1.0, command_id=1, step_index=0, action=CoilAction.UNCOIL,
                          rate_rad_s=1.0, target_extension=1.0)
    tag = sign_command(KEY, command)
    assert core.handle(command, 0.0, tag) is None
    run(core, 0.0, 0.5)
    assert core.handle(command, 0.5, tag) is None  # the same command again: accepted, not applied twice
    faster = CoilCommand(**{**vars(command), "rate_rad_s": 2.0})
    assert "authentication failed" in core.handle(faster, 0.5, tag)
    state = core.step(0.5)
    assert (state.last_command_id, state.last_rejected_command_id, state.state) == (1, 0, CoilStatus.UNCOILING)


def test_an_unauthenticated_command_leaves_the_rejected_id_alone_so_it_cannot_abort_the_sequencer():
    core, sender = CoilMechanismCore(CONFIG, key=PUBLIC), Sender(key=KEY)
    forged = CoilCommand(stamp_s=0.0, expires_s=1.0, command_id=1, step_index=0, action=CoilAction.UNCOIL,
                         rate_rad_s=2.0, target_extension=1.0)
    assert "authentication failed" in core.handle(forged, 0.0, bytes(64))
    assert "unauthenticated" in core.handle(forged, 0.0, b"")
    assert core.step(0.0).last_rejected_command_id == 0
    assert sender.send(core, CoilAction.UNCOIL, 0.1, rate_rad_s=1.0, target_extension=1.0) is None  # the real id 1
    state = core.step(0.1)
    assert (state.last_command_id, state.last_rejected_command_id) == (1, 0)
    sender.command_id = 0  # an authentic command refused (id 1 again, another action) is reported
    assert "replayed" in sender.send(core, CoilAction.STOP, 0.2)
    assert core.step(0.2).last_rejected_command_id == 1
