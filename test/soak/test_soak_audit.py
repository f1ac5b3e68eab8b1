"""The soak's audit: each of the four counts found when it happens, 0 when it does not."""
import random

from deploy_ros.sequencing import DEFAULT_SEQUENCE, Journal, load_sequence
from deploy_ros.soak.audit import FORGED_COMMAND_ID, Injection, Observation, audit
from deploy_ros.soak.faults import FIRST_KILL_AT_S, draw_scenario

SETS = {"set1": ["a", "b"], "set2": ["c"]}


def observation(**changes):
    seen = Observation(actuator_sets=SETS, set_order=["set1", "set2"])
    seen.fires = [(1.0, "a", 1), (1.0, "b", 2), (5.0, "c", 3)]
    seen.released_at = {"a": 2.0, "b": 2.5, "c": 6.0}
    for name, value in changes.items():
        setattr(seen, name, value)
    return seen


def test_a_clean_run_counts_nothing():
    assert audit(observation(), None).total() == 0


def test_a_second_fire_and_a_fire_before_the_earlier_set_released_are_counted():
    counts = audit(observation(fires=[(1.0, "a", 1), (1.0, "b", 2), (2.2, "c", 3), (4.0, "a", 4)]), None)
    assert (counts.fired_twice, counts.fired_out_of_order) == (1, 1)
    assert "a fired 2 times" in counts.details and any("before b released" in d for d in counts.details)


def test_commands_seen_without_a_journal_record_are_lost_entries(tmp_path):
    sequence = load_sequence(DEFAULT_SEQUENCE)
    journal = Journal.open(tmp_path / "j.jsonl", sequence, 0.0)
    journal.append("COIL_SENT", 0.1, step_index=0, action=1, command_id=1)
    journal.close()
    counts = audit(observation(command_ids={1, 2}, set_released_events=["set1"]), tmp_path / "j.jsonl")
    assert counts.journal_entries_lost == 2
    (tmp_path / "j.jsonl").write_text("garbage\n")
    assert audit(observation(), tmp_path / "j.jsonl").journal_entries_lost == 1


def test_a_bad_input_never_refused_or_a_forged_id_accepted_counts():
    injection = Injection(1.0, "forged ARM", "/deploy/release_command", ("/hp",), "unauthenticated")
    again = Injection(2.0, "forged ARM", "/deploy/release_command", ("/hp",), "unauthenticated")
    refused = [(2.1, "/hp", "/deploy/release_command", "x: unauthenticated: ...")]
    assert audit(observation(injections=[injection, again], rejections=refused), None).bad_inputs_accepted == 0
    assert audit(observation(injections=[injection]), None).bad_inputs_accepted == 1
    forged = observation(highest_accepted_id={"set1_arm0": FORGED_COMMAND_ID + 3})
    assert audit(forged, None).bad_inputs_accepted == 1


def test_fault_scenarios_are_reproducible_and_leave_the_bad_inputs_alone():
    scenarios = [draw_scenario(random.Random(7)) for _ in range(2)]
    assert scenarios[0] == scenarios[1]
    many = [draw_scenario(random.Random(seed)) for seed in range(200)]
    assert all(k.at_s >= FIRST_KILL_AT_S for scenario in many for k in scenario.kills)
    assert {k.process for scenario in many for k in scenario.kills} >= {"sequencer", "coil_mechanism", "monitor"}
