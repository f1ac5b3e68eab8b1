"""The journal: durable records, replay, torn tails, corruption, one writer at a time (the lock,
also after its holder is SIGKILLed), and restarting a deployment from it without firing anything
twice, including after a crash at every record boundary."""
import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from deploy_ros.model.messages import AckResult, ReleaseAction, SequencerState
from deploy_ros.sequencing import Journal, JournalError, JournalInUse, Outputs, SequencerCore, replay
from deploy_ros.sequencing import journal as journal_module
from sequencing_harness import (  # noqa: F401 (scratch is a fixture)
    IdealPlant, codes, commands_of, crash, default_mapping, deliver, make_core, make_sequence, ok_report,
    run_to_end, scratch)


def lines_of(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def write_records(journal, records):
    for record_type, fields in records:
        journal.append(record_type, 1.0, **fields)
    return journal


def sent(kind, command_id, actuator="set1_arm0", step=1):
    return (kind, {"step_index": step, "set_id": "set1", "actuator_id": actuator, "command_id": command_id})


def acked(command_id, result, actuator="set1_arm0", action=2, step=1):
    return ("ACK", {"step_index": step, "actuator_id": actuator, "command_id": command_id, "action": action,
                    "result": int(result), "reason": ""})


# ----------------------------------------------------------------------- records and replay


def test_every_record_is_fsynced_and_a_new_journal_fsyncs_its_directory(scratch, monkeypatch):
    sequence = make_sequence(scratch)
    fsynced, directories = [], []
    real_fsync = os.fsync
    monkeypatch.setattr(journal_module.os, "fsync", lambda fd: (fsynced.append(fd), real_fsync(fd)))
    monkeypatch.setattr(journal_module, "fsync_directory", lambda d: directories.append(d))
    journal = Journal.open(scratch / "j.jsonl", sequence, 0.0)
    assert directories == [scratch] and len(fsynced) == 1  # the OPEN record
    write_records(journal, [("STEP_STARTED", {"step_index": 0, "step_id": "uncoil"}), sent("ARM_SENT", 1)])
    assert len(fsynced) == 3
    assert [r["type"] for r in lines_of(scratch / "j.jsonl")] == ["OPEN", "STEP_STARTED", "ARM_SENT"]


def test_records_carry_sequence_numbers_and_a_crc(scratch):
    sequence = make_sequence(scratch)
    journal = Journal.open(scratch / "j.jsonl", sequence, 5.0)
    write_records(journal, [("HOLD", {"step_index": 0, "reason": "wind"})])
    records = lines_of(scratch / "j.jsonl")
    assert [r["seq"] for r in records] == [0, 1]
    assert records[0] == {"seq": 0, "type": "OPEN", "t": 5.0, "sequence_id": sequence.id,
                          "sequence_checksum": sequence.checksum, "crc": records[0]["crc"]}
    assert records[1]["reason"] == "wind" and isinstance(records[1]["crc"], int)


def test_replay_summarizes_what_happened(scratch):
    sequence = make_sequence(scratch)
    journal = Journal.open(scratch / "j.jsonl", sequence, 0.0)
    write_records(journal, [
        ("COIL_SENT", {"step_index": 0, "action": 1, "command_id": 1}),
        ("STEP_DONE", {"step_index": 0, "step_id": "uncoil"}),
        sent("ARM_SENT", 2, "set1_arm0"), sent("ARM_SENT", 3, "set1_arm1"),
        acked(2, AckResult.ACCEPTED, "set1_arm0", action=1), acked(3, AckResult.ACCEPTED, "set1_arm1", action=1),
        sent("FIRE_SENT", 4, "set1_arm0"), sent("FIRE_SENT", 5, "set1_arm1"),
        acked(4, AckResult.RELEASED, "set1_arm0"),
        ("ABORT", {"step_index": 1, "reason": "test"}),
    ])
    state = replay(scratch / "j.jsonl")
    assert (state.sequence_id, state.sequence_checksum) == (sequence.id, sequence.checksum)
    assert state.record_count == 11 and state.completed_steps == (0,) and state.last_command_id == 5
    assert state.released_actuators == {"set1_arm0"} and state.fired_actuators == {"set1_arm0", "set1_arm1"}
    assert [(f.actuator_id, f.command_id, f.step_index) for f in state.unconfirmed_fires] == [("set1_arm1", 5, 1)]
    assert state.released_sets == () and not state.complete
    assert state.last_run_abort_reason == "test" and state.torn_tail == ""


def test_a_failed_fire_is_unconfirmed_a_rejected_one_is_not(scratch):
    sequence = make_sequence(scratch)
    journal = Journal.open(scratch / "j.jsonl", sequence, 0.0)
    write_records(journal, [sent("FIRE_SENT", 1, "set1_arm0"), sent("FIRE_SENT", 2, "set1_arm1"),
                            acked(1, AckResult.FAILED, "set1_arm0"), acked(2, AckResult.REJECTED, "set1_arm1")])
    assert [f.actuator_id for f in replay(scratch / "j.jsonl").unconfirmed_fires] == ["set1_arm0"]


def test_torn_last_line_is_tolerated_reported_and_cut_on_open(scratch):
    sequence = make_sequence(scratch)
    path = scratch / "j.jsonl"
    crash(write_records(Journal.open(path, sequence, 0.0), [sent("ARM_SENT", 1)]))
    intact = path.read_bytes()
    path.write_bytes(intact + b'{"seq":2,"type":"FIRE_SEN')
    state = replay(path)
    assert state.record_count == 2 and "torn" in state.torn_tail and state.fired_actuators == frozenset()
    journal = Journal.open(path, sequence, 1.0)
    assert "torn" in journal.state.torn_tail
    write_records(journal, [sent("ARM_SENT", 2, "set1_arm1")])
    assert path.read_bytes().startswith(intact)
    assert [r["type"] for r in lines_of(path)] == ["OPEN", "ARM_SENT", "OPEN", "ARM_SENT"]
    assert replay(path).torn_tail == ""


def test_a_journal_torn_inside_its_first_record_starts_anew(scratch):
    sequence = make_sequence(scratch)
    path = scratch / "j.jsonl"
    path.write_bytes(b'{"seq":0,"ty')
    journal = Journal.open(path, sequence, 0.0)
    assert journal.state.record_count == 0 and journal.state.torn_tail
    assert [r["type"] for r in lines_of(path)] == ["OPEN"]


def damaged(lines, damage):
    """The journal lines with one kind of damage."""
    return {
        "checksum (crc)": lines[:2] + [lines[2].replace(b'"command_id":1', b'"command_id":7')] + lines[3:],
        "record number": lines[:1] + lines[2:],
        "not a JSON object": lines[:2] + [b"[1, 2]"] + lines[3:],
        "line 4": lines[:3] + [b"garbage"] + lines[4:],
    }[damage]


@pytest.mark.parametrize("damage", ["checksum (crc)", "record number", "not a JSON object", "line 4"])
def test_any_other_damage_is_refused(scratch, damage):
    sequence = make_sequence(scratch)
    path = scratch / "j.jsonl"
    crash(write_records(Journal.open(path, sequence, 0.0), [sent("ARM_SENT", 1), acked(1, 0, action=1),
                                                            ("HOLD", {"step_index": 1, "reason": ""})]))
    path.write_bytes(b"\n".join(damaged(path.read_bytes().splitlines(), damage)) + b"\n")
    with pytest.raises(JournalError, match="corrupt") as error:
        Journal.open(path, sequence, 1.0)
    assert damage in str(error.value)


def test_a_journal_that_does_not_begin_with_open_is_refused(scratch):
    path = scratch / "j.jsonl"
    path.write_bytes(journal_module._encode({"seq": 0, "type": "RESUME", "t": 0.0, "step_index": 0}))
    with pytest.raises(JournalError, match="the first record is not OPEN"):
        replay(path)


@pytest.mark.parametrize("records, expected", [
    ([sent("ARM_SENT", 2), sent("FIRE_SENT", 2)], "does not increase"),
    ([acked(9, 0)], "no journal record sent"),
    ([sent("FIRE_SENT", 1), acked(1, 1), acked(1, 1)], "second ACK"),
    ([("STEP_DONE", {"step_index": 1, "step_id": "release_set1"})], "done out of order"),
    ([("SET_RELEASED", {"step_index": 1, "set_id": "set1"})] * 2, "released twice"),
])
def test_records_no_sequencer_writes_are_refused(scratch, records, expected):
    sequence = make_sequence(scratch)
    path = scratch / "j.jsonl"
    write_records(Journal.open(path, sequence, 0.0), records)
    with pytest.raises(JournalError, match=expected):
        replay(path)


def test_a_journal_of_another_sequence_is_refused(scratch):
    crash(Journal.open(scratch / "j.jsonl", make_sequence(scratch), 0.0))
    mapping = default_mapping()
    mapping["id"] = "another"
    other = make_sequence(scratch, mapping, name="other.yaml")
    with pytest.raises(JournalError, match="belongs to sequence 'sspp-1p7m-3sq-2step'"):
        Journal.open(scratch / "j.jsonl", other, 1.0)


def test_records_must_have_their_fields(scratch):
    journal = Journal.open(scratch / "j.jsonl", make_sequence(scratch), 0.0)
    with pytest.raises(ValueError, match="needs fields"):
        journal.append("HOLD", 1.0, step_index=0)


def test_a_write_failure_is_a_journal_error_and_the_journal_stays_unusable(scratch):
    journal = Journal.open(scratch / "j.jsonl", make_sequence(scratch), 0.0)
    journal.close()
    with pytest.raises(JournalError, match="cannot write"):
        journal.append("RESUME", 1.0, step_index=0)
    with pytest.raises(JournalError, match="unusable"):
        journal.append("RESUME", 1.0, step_index=0)


def test_unreadable_journal_is_a_journal_error(scratch):
    with pytest.raises(JournalError, match="cannot read"):
        replay(scratch / "absent.jsonl")


# ------------------------------------------------------------------- one writer at a time


def test_a_second_open_is_refused_naming_the_journal_and_the_holder_and_changes_nothing(scratch):
    sequence = make_sequence(scratch)
    path = scratch / "j.jsonl"
    first = write_records(Journal.open(path, sequence, 0.0), [sent("ARM_SENT", 1)])
    lock = journal_module.lock_path(path)
    before = path.read_bytes(), lock.read_bytes()
    assert lock == scratch / "j.jsonl.lock" and before[1] == f"{os.getpid()}\n".encode()
    (scratch / "alias").symlink_to(scratch)
    for opener in (path, scratch / "alias" / "j.jsonl"):  # another spelling of the same file too
        with pytest.raises(JournalInUse) as error:
            Journal.open(opener, sequence, 1.0)
        message = str(error.value)
        assert f"journal {opener} is in use" in message and f"pid {os.getpid()}, this process" in message
        assert str(lock) in message
        assert isinstance(error.value, JournalError)
    assert (path.read_bytes(), lock.read_bytes()) == before
    write_records(first, [sent("ARM_SENT", 2, "set1_arm1")])  # the holder goes on undisturbed
    assert [r["type"] for r in lines_of(path)] == ["OPEN", "ARM_SENT", "ARM_SENT"]


def test_open_after_close_and_after_a_refused_open_works(scratch):
    sequence = make_sequence(scratch)
    path = scratch / "j.jsonl"
    journal = write_records(Journal.open(path, sequence, 0.0), [sent("ARM_SENT", 1)])
    journal.close()
    journal.close()  # a second close does nothing
    again = Journal.open(path, sequence, 1.0)
    assert again.state.record_count == 2 and again.state.last_command_id == 1
    again.close()
    intact = path.read_bytes()
    path.write_bytes(intact + b"garbage\n")
    with pytest.raises(JournalError, match="corrupt"):
        Journal.open(path, sequence, 2.0)  # refused: and it leaves nothing locked
    path.write_bytes(intact)
    Journal.open(path, sequence, 3.0).close()
    assert [r["type"] for r in lines_of(path)] == ["OPEN", "ARM_SENT", "OPEN", "OPEN"]


HOLDER = textwrap.dedent("""
    import sys, time
    from deploy_ros.sequencing import Journal, load_validated
    journal = Journal.open(sys.argv[1], load_validated(sys.argv[2]), 0.0)
    journal.append("HOLD", 0.5, step_index=0, reason="held by the child")
    print("LOCKED", flush=True)
    time.sleep(120)
""")


def test_open_after_the_holder_process_is_sigkilled_works(scratch):
    sequence = make_sequence(scratch)
    path = scratch / "j.jsonl"
    child = subprocess.Popen([sys.executable, "-c", HOLDER, str(path), str(scratch / "sequence.yaml")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = child.stdout.readline()
        assert line == "LOCKED\n", child.stderr.read() if child.poll() is not None else line
        with pytest.raises(JournalInUse, match=f"pid {child.pid};"):
            Journal.open(path, sequence, 1.0)
        child.send_signal(signal.SIGKILL)
        assert child.wait(10) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        child.stdout.close()
        child.stderr.close()
    journal = Journal.open(path, sequence, 2.0)  # the kernel dropped the dead holder's lock
    assert journal.state.record_count == 2 and journal.state.sequence_checksum == sequence.checksum
    assert journal_module.lock_path(path).read_text() == f"{os.getpid()}\n"
    journal.close()
    assert [(r["type"], r.get("reason")) for r in lines_of(path)] == [
        ("OPEN", None), ("HOLD", "held by the child"), ("OPEN", None)]


# ------------------------------------------------------------------- the core and its journal


def test_a_fire_whose_record_cannot_be_written_is_not_handed_out(scratch, monkeypatch):
    core = make_core(scratch)
    real_append = Journal.append

    def failing_append(journal, record_type, now, **fields):
        if record_type == "FIRE_SENT" and fields["actuator_id"] == "set1_arm2":
            raise JournalError("disk full")
        real_append(journal, record_type, now, **fields)
    monkeypatch.setattr(Journal, "append", failing_append)
    outputs, _ = run_to_end(core, IdealPlant(core._sequence))
    fires = commands_of(outputs, ReleaseAction.FIRE)
    assert [f.actuator_id for f in fires] == ["set1_arm0", "set1_arm1"]
    assert core.snapshot(1.0).state == SequencerState.ABORTED and "disk full" in core.snapshot(1.0).reason
    assert {c.actuator_id for c in commands_of(outputs, ReleaseAction.DISARM)} == {"set1_arm2", "set1_arm3"}
    assert "JOURNAL_FAILED" in codes(outputs)


def test_every_command_is_journaled_before_and_every_ack_after(scratch):
    core = make_core(scratch)
    outputs, _ = run_to_end(core, IdealPlant(core._sequence))
    records = lines_of(scratch / "journal.jsonl")
    sent_at = {r["command_id"]: r["seq"] for r in records if r["type"].endswith("_SENT")}
    assert sorted(sent_at) == [c.command_id for o in outputs for c in o.commands]
    acks = [r for r in records if r["type"] == "ACK"]
    assert len(acks) == 16 and all(sent_at[r["command_id"]] < r["seq"] for r in acks)
    kinds = [r["type"] for r in records]
    assert kinds[:4] == ["OPEN", "STEP_STARTED", "COIL_SENT", "STEP_DONE"] and kinds[-1] == "COMPLETE"
    assert kinds.count("SET_RELEASED") == 2 and kinds.count("STEP_DONE") == 4


def journal_prefix(source, destination, records, torn=False):
    """Copy the first `records` lines of a journal, plus half of the next when `torn`."""
    lines = source.read_bytes().splitlines(keepends=True)
    data = b"".join(lines[:records])
    if torn and records < len(lines):
        data += lines[records][: len(lines[records]) // 2]
    destination.write_bytes(data)


def physically_released(records, fires_went_out):
    """Hairpins out at the crash: every acknowledged release, and unacknowledged fires if they went out."""
    acked = {r["actuator_id"] for r in records if r["type"] == "ACK" and r["result"] in (1, 2)}
    fired = {r["actuator_id"] for r in records if r["type"] == "FIRE_SENT"}
    return acked | (fired if fires_went_out else set())


def test_restart_after_a_crash_at_every_record_boundary_never_fires_twice(scratch):
    original = make_core(scratch, journal_name="original.jsonl")
    run_to_end(original, IdealPlant(original._sequence))
    source = scratch / "original.jsonl"
    count = len(source.read_bytes().splitlines())
    restarts = 0
    for records in range(count + 1):
        for torn in (False, True):
            for fires_went_out in (False, True):
                name = f"crash_{records}_{torn}_{fires_went_out}.jsonl"
                journal_prefix(source, scratch / name, records, torn)
                prefix = lines_of(scratch / name) if not torn else \
                    [json.loads(line) for line in (scratch / name).read_bytes().splitlines()[:records]]
                released_before = physically_released(prefix, fires_went_out)
                acked_before = physically_released(prefix, False)
                last_id = max([r["command_id"] for r in prefix if "command_id" in r and r["type"] != "ACK"],
                              default=0)
                core = make_core(scratch, sequence=original._sequence, now=100.0, journal_name=name)
                if torn and records < count:
                    assert "JOURNAL_TORN_TAIL" in codes(Outputs(events=core.startup_events))
                plant = IdealPlant(core._sequence, released=released_before)
                unconfirmed = {r["actuator_id"] for r in prefix if r["type"] == "FIRE_SENT"} - acked_before
                if unconfirmed:
                    assert core.snapshot(100.0).state == SequencerState.SAFE_HOLD
                    assert core.start(100.0).accepted is False  # an operator must decide first
                    assert core.resume(100.0).accepted
                run_to_end(core, plant, now=100.0)
                assert core.snapshot(200.0).state == SequencerState.COMPLETE, name
                new_fires = [c for c in plant.log if c.action == ReleaseAction.FIRE]
                assert not {c.actuator_id for c in new_fires} & acked_before, f"{name}: re-fired a released hairpin"
                assert {c.actuator_id for c in new_fires} <= (set(plant.sequence.actuator_sets["set1"])
                                                               | set(plant.sequence.actuator_sets["set2"]))
                assert all(c.command_id > last_id for c in plant.log), f"{name}: command id reused"
                for actuator in ("set1_arm0", "set1_arm3", "set2_arm1"):
                    assert (actuator in released_before) + plant.releases[actuator] == 1, name
                final = replay(scratch / name)
                assert final.complete and final.released_sets == ("set1", "set2") and not final.unconfirmed_fires
                restarts += 1
    assert restarts == 4 * (count + 1) and count > 40


def test_restart_resumes_at_the_first_incomplete_step_with_higher_command_ids(scratch):
    original = make_core(scratch, journal_name="a.jsonl")
    plant = IdealPlant(original._sequence)
    run_to_end(original, plant)
    records = lines_of(scratch / "a.jsonl")
    cut = next(r["seq"] for r in records if r["type"] == "STEP_STARTED" and r["step_index"] == 2)
    journal_prefix(scratch / "a.jsonl", scratch / "b.jsonl", cut)
    core = make_core(scratch, sequence=original._sequence, now=50.0, journal_name="b.jsonl")
    snap = core.snapshot(50.0)
    assert (snap.state, snap.step_index, snap.released_sets) == (SequencerState.READY, 2, ("set1",))
    assert "JOURNAL_RESTORED" in codes(Outputs(events=core.startup_events))
    outputs = deliver(core, plant, core.on_monitor(ok_report(50.0, 2), 50.0), 50.0)
    outputs += deliver(core, plant, core.start(50.0), 50.0)
    arms = commands_of(outputs, ReleaseAction.ARM)
    assert [a.actuator_id for a in arms] == [f"set2_arm{k}" for k in range(4)]
    assert arms[0].command_id == 10  # the journal's last was 9 (set1's last FIRE)


def test_unacknowledged_fire_starts_in_safe_hold_and_resume_refires_only_those(scratch):
    original = make_core(scratch, journal_name="a.jsonl")
    run_to_end(original, IdealPlant(original._sequence))
    records = lines_of(scratch / "a.jsonl")
    cut = next(r["seq"] for r in records if r["type"] == "ACK" and r["action"] == 2 and r["actuator_id"] == "set1_arm2")
    journal_prefix(scratch / "a.jsonl", scratch / "b.jsonl", cut)  # set1_arm0/1 acked, arm2/3 not
    core = make_core(scratch, sequence=original._sequence, now=50.0, journal_name="b.jsonl")
    snap = core.snapshot(50.0)
    assert snap.state == SequencerState.SAFE_HOLD
    assert "set1_arm2" in snap.reason and "set1_arm3" in snap.reason and "set1_arm0" not in snap.reason
    assert "SAFE_HOLD" in codes(Outputs(events=core.startup_events))
    assert not core.confirm_step(1, 50.0).accepted
    assert core.resume(50.1).accepted and core.snapshot(50.1).state == SequencerState.READY
    plant = IdealPlant(core._sequence, released={"set1_arm0", "set1_arm1", "set1_arm2"})  # arm2's fire went out
    outputs, _ = run_to_end(core, plant, now=50.2)
    assert [c.actuator_id for c in plant.log if c.action == ReleaseAction.ARM][:2] == ["set1_arm2", "set1_arm3"]
    assert [c.actuator_id for c in plant.log if c.action == ReleaseAction.FIRE][0] == "set1_arm3"
    assert "UNEXPECTED_RELEASE" not in codes(outputs)  # arm2's ALREADY_RELEASED is expected: we fired it
    assert plant.releases["set1_arm2"] == 0 and plant.releases["set1_arm3"] == 1
    assert core.snapshot(60.0).state == SequencerState.COMPLETE


def test_operator_may_abort_from_safe_hold(scratch):
    sequence = make_sequence(scratch)
    journal = Journal.open(scratch / "j.jsonl", sequence, 0.0)
    crash(write_records(journal, [sent("FIRE_SENT", 1)]))
    core = SequencerCore(sequence, Journal.open(scratch / "j.jsonl", sequence, 1.0), 1.0)
    assert core.snapshot(1.0).state == SequencerState.SAFE_HOLD
    out = core.abort("actuator status unknown", 1.1)
    assert out.accepted and core.snapshot(1.1).state == SequencerState.ABORTED and out.commands == ()


def test_a_failed_fire_also_needs_an_operator(scratch):
    sequence = make_sequence(scratch)
    journal = Journal.open(scratch / "j.jsonl", sequence, 0.0)
    crash(write_records(journal, [sent("FIRE_SENT", 1), acked(1, AckResult.FAILED)]))
    core = SequencerCore(sequence, Journal.open(scratch / "j.jsonl", sequence, 1.0), 1.0)
    assert core.snapshot(1.0).state == SequencerState.SAFE_HOLD


def test_a_new_core_after_an_abort_goes_on_from_the_journal(scratch):
    core = make_core(scratch)
    plant = IdealPlant(core._sequence)
    run_to_end(core, plant, limit=0)  # stops early: set1 released, settling
    core.abort("operator stop", 5.0)
    crash(core)
    restarted = make_core(scratch, sequence=core._sequence, now=10.0)
    restored = [e.detail for e in restarted.startup_events if e.code == "JOURNAL_RESTORED"]
    assert restarted.snapshot(10.0).state == SequencerState.READY
    assert "previous run aborted: operator: operator stop" in restored[0]
    run_to_end(restarted, plant, now=10.0)
    assert restarted.snapshot(20.0).state == SequencerState.COMPLETE
    assert restarted.snapshot(20.0).released_sets == ("set1", "set2")
    assert all(count == 1 for count in plant.fires.values()) and len(plant.fires) == 8


def test_a_completed_journal_gives_a_complete_core(scratch):
    core = make_core(scratch)
    run_to_end(core, IdealPlant(core._sequence))
    crash(core)
    again = make_core(scratch, sequence=core._sequence, now=10.0)
    assert again.snapshot(10.0).state == SequencerState.COMPLETE
    assert not again.start(10.0).accepted


def test_a_journal_that_does_not_fit_the_sequence_is_refused(scratch):
    sequence = make_sequence(scratch)
    journal = Journal.open(scratch / "j.jsonl", sequence, 0.0)
    crash(write_records(journal, [sent("FIRE_SENT", 1, actuator="ghost_arm")]))
    with pytest.raises(JournalError, match="does not fit.*ghost_arm"):
        SequencerCore(sequence, Journal.open(scratch / "j.jsonl", sequence, 1.0), 1.0)
