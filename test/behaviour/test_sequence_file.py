"""The sequence file: loading, checksum, every validation rule, atomic writing."""
import hashlib
import math
import os

import pytest
import yaml

from deploy_ros.sequencing import (
    SequenceError, compute_checksum, load_sequence, load_validated, validate, write_sequence)
from deploy_ros.sequencing.sequence import MAX_SEQUENCE_BYTES, canonical_json, sequence_from_document
from sequencing_harness import DEFAULT_SEQUENCE_FILE, default_mapping


def errors_of(mapping, known_actuators=None):
    """validate() of a mapping given the right checksum."""
    sequence = sequence_from_document({"sequence": mapping, "checksum": compute_checksum(mapping)})
    return validate(sequence, known_actuators)


def step(mapping, step_id):
    return next(s for s in mapping["steps"] if s["id"] == step_id)


def test_default_sequence_is_the_prototypes_two_step_release_and_valid():
    sequence = load_validated(DEFAULT_SEQUENCE_FILE)
    assert sequence.id == "sspp-1p7m-3sq-2step"
    assert [(s.kind, s.set_id, s.squares) for s in sequence.steps] == [
        ("uncoil", None, None), ("release", "set1", (1,)), ("release", "set2", (2, 3)), ("tension", None, None)]
    assert dict(sequence.actuator_sets) == {f"set{k}": tuple(f"set{k}_arm{a}" for a in range(4)) for k in (1, 2)}
    raw = yaml.safe_load(DEFAULT_SEQUENCE_FILE.read_text())
    assert sequence.declared_checksum == sequence.checksum == compute_checksum(raw["sequence"])
    assert sequence.steps[0].rate_rad_s == 0.5 and sequence.steps[3].tension_n == 3.0


def test_checksum_is_sha256_of_canonical_json_independent_of_key_order():
    mapping = default_mapping()
    reordered = dict(reversed(list(default_mapping().items())))
    assert compute_checksum(mapping) == compute_checksum(reordered)
    assert canonical_json(mapping) == canonical_json(reordered)
    assert canonical_json({"b": {"c": "x"}, "a": [1, 2.5]}) == '{"a":[1,2.5],"b":{"c":"x"}}'
    assert compute_checksum(mapping) == "sha256:" + hashlib.sha256(canonical_json(mapping).encode()).hexdigest()
    mapping["steps"][1]["ack_timeout_s"] = 1.5
    assert compute_checksum(mapping) != compute_checksum(reordered)


def test_write_then_load_round_trips(tmp_path):
    mapping = default_mapping()
    written = write_sequence(tmp_path / "s.yaml", mapping)
    loaded = load_validated(tmp_path / "s.yaml")
    assert loaded == written
    assert loaded.checksum == compute_checksum(mapping)
    assert os.listdir(tmp_path) == ["s.yaml"]  # no temp file left behind


def test_write_accepts_tuples_and_replaces_an_existing_file(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("old content")
    mapping = default_mapping()
    mapping["actuators"]["set1"] = tuple(mapping["actuators"]["set1"])
    write_sequence(path, mapping)
    assert load_validated(path).actuator_sets["set1"] == tuple(mapping["actuators"]["set1"])


def test_write_refuses_an_invalid_sequence_and_leaves_the_file_alone(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("previous")
    mapping = default_mapping()
    step(mapping, "release_set2")["set"] = "set1"
    with pytest.raises(SequenceError, match="already released"):
        write_sequence(path, mapping)
    assert path.read_text() == "previous"
    assert os.listdir(tmp_path) == ["s.yaml"]


def test_edited_file_is_refused_for_checksum_mismatch(tmp_path):
    path = tmp_path / "s.yaml"
    write_sequence(path, default_mapping())
    path.write_text(path.read_text().replace("settle_timeout_s: 10.0", "settle_timeout_s: 11.0", 1))
    with pytest.raises(SequenceError, match="checksum mismatch") as error:
        load_validated(path)
    assert len(error.value.reasons) == 1


def test_missing_and_malformed_checksums_are_refused():
    mapping = default_mapping()
    no_checksum = sequence_from_document({"sequence": mapping})
    assert validate(no_checksum) == ["checksum is missing"]
    bad = sequence_from_document({"sequence": mapping, "checksum": "md5:1234"})
    assert validate(bad) == ["checksum 'md5:1234' is not of the form sha256:<64 lowercase hex digits>"]


@pytest.mark.parametrize("edit, expected", [
    (lambda m: step(m, "uncoil").update(kind="unfold"), "step 0 'uncoil': kind 'unfold' is not one of"),
    (lambda m: step(m, "uncoil").pop("kind"), "step 0 'uncoil': kind is missing"),
    (lambda m: step(m, "release_set1").update(set="set9"), "step 1 'release_set1': unknown set 'set9'"),
    (lambda m: step(m, "release_set1").pop("set"), "step 1 'release_set1': set is missing"),
    (lambda m: step(m, "release_set2").update(set="set1"),
     "step 2 'release_set2': set 'set1' is already released by step 1 'release_set1'"),
    (lambda m: step(m, "release_set2").update(squares=[1, 2, 3]),
     "step 2 'release_set2': square 1 is already released by step 1 'release_set1'"),
    (lambda m: step(m, "release_set1").update(squares=[0]), "step 1 'release_set1': square 0 is not valid"),
    (lambda m: step(m, "release_set1").update(squares=[]), "step 1 'release_set1': squares is missing or empty"),
    (lambda m: step(m, "release_set1").pop("ack_timeout_s"), "step 1 'release_set1': ack_timeout_s is missing"),
    (lambda m: step(m, "release_set1").update(settle_timeout_s=0),
     "step 1 'release_set1': settle_timeout_s must be a positive finite number, not 0.0"),
    (lambda m: step(m, "tension").update(ack_timeout_s=-1.0),
     "step 3 'tension': ack_timeout_s must be a positive finite number, not -1.0"),
    (lambda m: step(m, "tension").update(ack_timeout_s=math.inf),
     "step 3 'tension': ack_timeout_s must be a positive finite number, not inf"),
    (lambda m: step(m, "uncoil").update(settle_timeout_s=math.nan),
     "step 0 'uncoil': settle_timeout_s must be a positive finite number, not nan"),
    (lambda m: step(m, "uncoil").pop("rate_rad_s"), "step 0 'uncoil': rate_rad_s is missing"),
    (lambda m: step(m, "uncoil").update(rate_rad_s=0.0), "step 0 'uncoil': rate_rad_s must be a positive"),
    (lambda m: step(m, "tension").pop("tension_n"), "step 3 'tension': tension_n is missing"),
    (lambda m: step(m, "tension").update(rate_rad_s=1.0),
     "step 3 'tension': field 'rate_rad_s' does not belong to a tension step"),
    (lambda m: step(m, "release_set2").update(id="release_set1"),
     "step 2 'release_set1': duplicate step id (also step 1)"),
    (lambda m: step(m, "uncoil").update(id=""), "step 0: id is missing or empty"),
    (lambda m: m["actuators"].update(set2=[]), "sequence.actuators.set2: the set has no actuators"),
    (lambda m: m["actuators"]["set2"].append("set1_arm0"),
     "sequence.actuators.set2: actuator 'set1_arm0' is already listed in set1"),
    (lambda m: m.update(actuators={}), "sequence.actuators: no actuator sets"),
    (lambda m: m.update(steps=[]), "sequence.steps: the sequence has no steps"),
    (lambda m: m.update(id=""), "sequence.id is missing or empty"),
    (lambda m: m["steps"].insert(0, m["steps"].pop(1)),
     "step 1 'uncoil': a uncoil step after a release step (the order must be uncoil, releases, tension)"),
    (lambda m: m["steps"].insert(1, m["steps"].pop(3)),
     "step 2 'release_set1': a release step after a tension step"),
    (lambda m: m["steps"].insert(1, dict(step(m, "uncoil"), id="uncoil_again")),
     "step 1 'uncoil_again': a second uncoil step (at most one is allowed)"),
    (lambda m: m["steps"].append(dict(step(m, "tension"), id="tension_again")),
     "step 4 'tension_again': a second tension step (at most one is allowed)"),
])
def test_each_rule_refuses_with_a_reason_naming_step_and_field(edit, expected):
    mapping = default_mapping()
    edit(mapping)
    errors = errors_of(mapping)
    assert any(e.startswith(expected) for e in errors), errors


def test_square_order_is_left_to_the_planner():
    mapping = default_mapping()
    step(mapping, "release_set1")["squares"] = [3]
    step(mapping, "release_set2")["squares"] = [1, 2]
    assert errors_of(mapping) == []


def test_uncoil_and_tension_are_optional():
    mapping = default_mapping()
    mapping["steps"] = [s for s in mapping["steps"] if s["kind"] == "release"]
    assert errors_of(mapping) == []


def test_every_reason_is_reported_at_once():
    mapping = default_mapping()
    step(mapping, "uncoil")["kind"] = "unfold"
    step(mapping, "release_set1")["ack_timeout_s"] = 0
    step(mapping, "release_set2")["set"] = "set1"
    errors = errors_of(mapping)
    assert len(errors) == 3, errors


def test_actuators_unknown_to_the_system_are_refused():
    inventory = [f"set{k}_arm{a}" for k in (1, 2) for a in range(4) if (k, a) != (2, 3)]
    assert errors_of(default_mapping(), known_actuators=inventory) == [
        "sequence.actuators.set2: unknown actuator 'set2_arm3' (not in the system)"]


@pytest.mark.parametrize("text, expected", [
    ("sequence: [unclosed", "not valid YAML"),
    ("", "must be a mapping"),
    ("- a\n- b\n", "must be a mapping"),
    ("sequence: 3\nchecksum: x\n", "'sequence' is missing or is not a mapping"),
    ("checksum: x\n", "'sequence' is missing or is not a mapping"),
    ("sequence: {id: a}\nsequence: {id: b}\n", "appears twice"),
    ("sequence: {id: a, steps: {}}\n", "sequence.steps must be a list of steps"),
    ("sequence: {id: a, actuators: [x]}\n", "sequence.actuators must be a mapping"),
    ("sequence: {id: a, actuators: {set1: x}}\n", "sequence.actuators.set1 must be a list of strings"),
    ("sequence: {id: a, steps: [3]}\n", "step 0 must be a mapping"),
    ("sequence: {id: a, steps: [{id: u, ack_timeout_s: soon}]}\n", "step 0.ack_timeout_s must be a number"),
    ("sequence: {id: a, steps: [{id: u, ack_timeout_s: true}]}\n", "step 0.ack_timeout_s must be a number"),
    ("sequence: {id: a, steps: [{id: u, squares: [1, two]}]}\n", "step 0.squares must be a list of integers"),
    ("sequence: {id: a, steps: [{id: u, ack_timout_s: 1}]}\n", "step 0: unknown field 'ack_timout_s'"),
    ("sequence: {id: 7}\n", "sequence.id must be a string"),
    ("sequence: {id: a, extra: 1}\nchecksum: x\nsignature: y\n", "unknown top-level key 'signature'"),
    ("sequence: {id: a, when: 2024-01-01}\n", "unknown field 'when'"),
])
def test_malformed_files_give_a_sequence_error_not_a_traceback(tmp_path, text, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SequenceError) as error:
        load_validated(path)
    assert expected in str(error.value)


def test_type_errors_are_all_listed():
    with pytest.raises(SequenceError) as error:
        sequence_from_document({"sequence": {"id": 1, "description": 2, "steps": [{"kind": 3}]}, "checksum": 4})
    assert len(error.value.reasons) == 4


def test_unreadable_file_is_a_sequence_error(tmp_path):
    with pytest.raises(SequenceError, match="cannot read"):
        load_sequence(tmp_path / "absent.yaml")


def test_write_sequence_refuses_non_plain_data(tmp_path):
    mapping = default_mapping()
    mapping["description"] = object()
    with pytest.raises(SequenceError, match="not plain data"):
        write_sequence(tmp_path / "s.yaml", mapping)


def test_only_a_regular_file_of_bounded_size_is_read_and_a_fifo_does_not_block(tmp_path):
    import os
    import threading

    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    done = threading.Event()
    errors = []

    def load():
        try:
            load_sequence(fifo)
        except SequenceError as error:
            errors.append(str(error))
        done.set()

    threading.Thread(target=load, daemon=True).start()
    assert done.wait(5.0), "reading a FIFO nobody writes to blocked"
    assert "not a regular file" in errors[0]
    for path, reason in ((tmp_path, "directory"), (tmp_path / "missing.yaml", "No such file")):
        with pytest.raises(SequenceError, match=reason):
            load_sequence(path)
    big = tmp_path / "big.yaml"
    big.write_text("#" * (MAX_SEQUENCE_BYTES + 1))
    with pytest.raises(SequenceError, match="more than the"):
        load_sequence(big)
