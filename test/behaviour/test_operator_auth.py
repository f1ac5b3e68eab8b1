"""Operator authority, pure: requests signed field-wise with the operator's key, the gate that
admits them (signature, counter, freshness), and the planner judging a sequence's release order."""
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, module_from_parameters, structure_section
from deploy_ros.model.messages import (
    ConfirmStepRequest, OperatorCommandRequest, RunDeploymentGoal, ValidateSequenceRequest)
from deploy_ros.planning.admissibility import release_order_problems
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.security.keys import OPERATOR, SEQUENCER, derive_private_key
from deploy_ros.security.operator import MAX_REQUEST_AGE_S, OperatorGate, OperatorSigner, sign_request
from deploy_ros.sequencing import DEFAULT_SEQUENCE, SequenceError, compute_checksum, load_validated, parse_sequence
from deploy_ros.sequencing.sequence import MAX_SEQUENCE_BYTES

MASTER = bytes(range(32))
OPERATOR_KEY = derive_private_key(MASTER, OPERATOR)
NOW = 1_700_000_000.25
REQUESTS = [
    RunDeploymentGoal("sha256:" + "ab" * 32, True, NOW, 7),
    OperatorCommandRequest("resume", "checked: out", NOW, 7),
    ConfirmStepRequest(2, NOW, 7),
    ValidateSequenceRequest("sequence: {}\n", True, NOW, 7),
]
FORGED_FIELD = {RunDeploymentGoal: {"sequence_checksum": ""}, OperatorCommandRequest: {"reason": "x"},
                ConfirmStepRequest: {"step_index": 3}, ValidateSequenceRequest: {"sequence_yaml": "other"}}
"""Per request type: a change of the field that says what to do."""


def _gate():
    return OperatorGate(OPERATOR_KEY.public_key())


@pytest.mark.parametrize("request_", REQUESTS, ids=lambda r: type(r).__name__)
def test_the_operators_signed_request_is_admitted_once(request_):
    gate = _gate()
    tag = sign_request(OPERATOR_KEY, request_)
    assert len(tag) == 64 and gate.check(request_, tag, NOW + 0.1) is None
    assert gate.check(request_, list(tag), NOW + 0.1) is None  # as rclpy gives uint8[]
    gate.admit(request_)
    assert gate.check(request_, tag, NOW + 0.1) == "replayed or out of order: auth_counter 7 is not after the last accepted 7"
    later = replace(request_, auth_counter=8)
    assert gate.check(later, sign_request(OPERATOR_KEY, later), NOW + 0.2) is None


@pytest.mark.parametrize("request_", REQUESTS, ids=lambda r: type(r).__name__)
def test_unsigned_forged_and_other_principals_requests_are_refused(request_):
    gate = _gate()
    tag = sign_request(OPERATOR_KEY, request_)
    assert gate.check(request_, b"", NOW).startswith("unauthenticated: auth_tag is empty")
    forged = replace(request_, **FORGED_FIELD[type(request_)])
    assert gate.check(forged, tag, NOW).startswith("authentication failed")
    assert gate.check(replace(request_, auth_counter=8), tag, NOW).startswith("authentication failed")
    assert gate.check(replace(request_, stamp_s=NOW + 1e-6), tag, NOW).startswith("authentication failed")
    sequencer_tag = sign_request(derive_private_key(MASTER, SEQUENCER), request_)
    assert gate.check(request_, sequencer_tag, NOW).startswith("authentication failed")
    other_run = sign_request(derive_private_key(bytes(32), OPERATOR), request_)
    assert gate.check(request_, other_run, NOW).startswith("authentication failed")
    assert gate.check(request_, tag[:32], NOW).startswith("authentication failed")
    assert gate.last_counter == 0  # checking changes nothing


def test_a_signed_resume_is_not_a_signed_hold_and_bools_are_covered():
    gate = _gate()
    resume = OperatorCommandRequest("resume", "r", NOW, 3)
    assert gate.check(replace(resume, command="hold"), sign_request(OPERATOR_KEY, resume), NOW).startswith(
        "authentication failed")
    goal = RunDeploymentGoal("", False, NOW, 3)
    assert gate.check(replace(goal, step_mode=True), sign_request(OPERATOR_KEY, goal), NOW).startswith(
        "authentication failed")
    check = ValidateSequenceRequest("x", False, NOW, 3)
    assert gate.check(replace(check, load=True), sign_request(OPERATOR_KEY, check), NOW).startswith(
        "authentication failed")


def test_stale_and_future_requests_are_refused():
    gate = _gate()
    old = ConfirmStepRequest(1, NOW - MAX_REQUEST_AGE_S - 0.01, 5)
    assert gate.check(old, sign_request(OPERATOR_KEY, old), NOW).startswith("stale: stamped 10.010 s ago")
    ahead = ConfirmStepRequest(1, NOW + 0.6, 5)
    assert gate.check(ahead, sign_request(OPERATOR_KEY, ahead), NOW).startswith("stamped 0.600 s in the future")
    edge = ConfirmStepRequest(1, NOW - MAX_REQUEST_AGE_S + 0.01, 5)
    assert gate.check(edge, sign_request(OPERATOR_KEY, edge), NOW) is None


def test_a_counter_out_of_range_is_malformed_not_an_exception():
    request = ConfirmStepRequest(1, NOW, 2 ** 64)
    assert _gate().check(request, b"\0" * 64, NOW).startswith("malformed request: auth_counter")


def test_admit_keeps_the_highest_counter_and_a_gate_without_key_admits_anything():
    gate = _gate()
    gate.admit(ConfirmStepRequest(1, NOW, 9))
    gate.admit(ConfirmStepRequest(1, NOW, 4))  # a goal checked before a later confirm, admitted after it
    assert gate.last_counter == 9
    off = OperatorGate(None)
    assert not off.enabled and off.check(REQUESTS[0], b"", NOW) is None


def test_the_signer_counts_up_from_the_wall_clock_and_leaves_requests_unsigned_without_a_key():
    wall = iter([100, 100, 50, 500])
    signer = OperatorSigner(OPERATOR_KEY, wall_ns=lambda: next(wall))
    assert [signer.next_counter() for _ in range(4)] == [100, 101, 102, 500]
    assert signer.tag(REQUESTS[1]) == sign_request(OPERATOR_KEY, REQUESTS[1])
    unsigned = OperatorSigner(None)
    assert unsigned.next_counter() == 0 and unsigned.tag(REQUESTS[1]) == b""


# ------------------------------------------------------------------ sequences from requests

PARAMS = structure_section(DEFAULT_STRUCTURE)
MODULE = module_from_parameters(PARAMS["structure"])
LIMITS = PlanningLimits.from_parameters(PARAMS["planning"])


def reordered_text() -> str:
    """The default sequence releasing set 2 (squares 2, 3) before set 1, with a valid checksum."""
    mapping = yaml.safe_load(Path(DEFAULT_SEQUENCE).read_text())["sequence"]
    mapping["id"] += "-reordered"
    mapping["steps"][1], mapping["steps"][2] = mapping["steps"][2], mapping["steps"][1]
    return yaml.safe_dump({"sequence": mapping, "checksum": compute_checksum(mapping)}, sort_keys=False)


def test_the_default_sequence_is_admissible_for_the_prototype():
    assert release_order_problems(load_validated(DEFAULT_SEQUENCE).release_groups, MODULE, LIMITS) == []


def test_a_sequence_releasing_set_2_before_set_1_is_refused_with_the_planners_reason():
    sequence = parse_sequence(reordered_text())
    problems = release_order_problems(sequence.release_groups, MODULE, LIMITS)
    assert problems and all(p.startswith("release order 2,3|1 is inadmissible for the structure: ") for p in problems)
    assert any("centre cord goes slack" in p for p in problems)


def test_a_sequence_leaving_a_square_out_does_not_fit_the_structure():
    mapping = yaml.safe_load(Path(DEFAULT_SEQUENCE).read_text())["sequence"]
    mapping["steps"][2]["squares"] = [2]
    sequence = parse_sequence(yaml.safe_dump({"sequence": mapping, "checksum": compute_checksum(mapping)}))
    problems = release_order_problems(sequence.release_groups, MODULE, LIMITS)
    assert problems == ["the release steps do not fit the 3-square structure: square 3 is never released"]


def test_contents_are_parsed_as_a_file_is_and_bounded():
    text = Path(DEFAULT_SEQUENCE).read_text()
    assert parse_sequence(text) == load_validated(DEFAULT_SEQUENCE)
    with pytest.raises(SequenceError, match="sequence_yaml is not valid YAML"):
        parse_sequence("a: [", "sequence_yaml")
    with pytest.raises(SequenceError, match=f"more than the {MAX_SEQUENCE_BYTES}"):
        parse_sequence("#" * (MAX_SEQUENCE_BYTES + 1), "sequence_yaml")
