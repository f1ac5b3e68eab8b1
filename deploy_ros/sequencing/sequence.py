"""The deployment sequence file: YAML in, frozen dataclasses out, every reason for refusal listed.

A file is a mapping with two keys: `sequence` (the content) and `checksum`, which is
"sha256:" + the hex SHA-256 of the canonical JSON of the `sequence` mapping (see
`canonical_json`). The planner writes files with `write_sequence`; the sequencer loads them with
`load_validated` and refuses any file whose checksum does not match its content.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import stat
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import yaml

from deploy_ros.model.durable import write_text_atomically
from deploy_ros.model.files import config_path
from deploy_ros.model.validation import is_finite_number

DEFAULT_SEQUENCE = config_path("sequence_default.yaml")
"""The package's default sequence: the 1.7 m prototype's 2-step deployment."""

UNCOIL, RELEASE, TENSION = "uncoil", "release", "tension"
STEP_KINDS = (UNCOIL, RELEASE, TENSION)
"""Step kinds in the only order a sequence may use them: uncoil, then releases, then tension."""

COMMON_STEP_FIELDS = ("id", "kind", "ack_timeout_s", "settle_timeout_s")
KIND_FIELDS = {UNCOIL: ("rate_rad_s",), RELEASE: ("set", "squares"), TENSION: ("tension_n",)}
"""Fields a step may have beyond COMMON_STEP_FIELDS, by kind; every one listed is required."""

CHECKSUM_PATTERN = re.compile(r"^sha256:[0-9a-f]{64}$")


class SequenceError(ValueError):
    """A sequence file that cannot be used; `reasons` lists every problem found."""

    def __init__(self, reasons: list[str] | str):
        self.reasons = [reasons] if isinstance(reasons, str) else list(reasons)
        super().__init__("; ".join(self.reasons))


@dataclass(frozen=True)
class Step:
    """One step as written in the file; a field the file omits is None (validate reports it)."""

    index: int
    id: str | None
    kind: str | None
    ack_timeout_s: float | None
    settle_timeout_s: float | None
    set_id: str | None = None
    squares: tuple[int, ...] | None = None
    rate_rad_s: float | None = None
    tension_n: float | None = None

    @property
    def label(self) -> str:
        """How messages name this step: its index and, when it has one, its id."""
        return f"step {self.index} '{self.id}'" if self.id else f"step {self.index}"

    def field_value(self, name: str):
        """The value of a file field by its name in the file ("set" is `set_id`)."""
        return self.set_id if name == "set" else getattr(self, name)


@dataclass(frozen=True)
class Sequence:
    """A loaded sequence. `checksum` is computed from the content; `declared_checksum` is the file's."""

    id: str | None
    description: str
    actuator_sets: Mapping[str, tuple[str, ...]]
    steps: tuple[Step, ...]
    checksum: str
    declared_checksum: str | None

    @property
    def release_groups(self) -> tuple[tuple[int, ...], ...]:
        """The squares of each release step, in the sequence's order (the scheme it runs)."""
        return tuple(tuple(step.squares or ()) for step in self.steps if step.kind == RELEASE)


def canonical_json(mapping: Mapping) -> str:
    """The one JSON text of a mapping that the checksum covers: sorted keys, no spaces, ASCII."""
    return _json(mapping, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def _json(value: object, **options) -> str:
    """json.dumps, with SequenceError for anything that is not plain data."""
    try:
        return json.dumps(value, **options)
    except (TypeError, ValueError) as error:
        raise SequenceError(f"sequence content is not plain data (strings, numbers, lists, mappings): {error}")


def compute_checksum(mapping: Mapping) -> str:
    """The checksum of a `sequence` mapping: "sha256:" + hex SHA-256 of its canonical JSON."""
    return "sha256:" + hashlib.sha256(canonical_json(mapping).encode("ascii")).hexdigest()


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (PyYAML keeps the last silently)."""

    def construct_mapping(self, node, deep=False):
        keys = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in keys:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} appears twice in one mapping", key_node.start_mark)
            keys.add(key)
        return super().construct_mapping(node, deep=deep)


MAX_SEQUENCE_BYTES = 1 << 20
"""A sequence file is a few kB; anything over this is refused unread."""


def read_bounded(path: str | Path, limit: int = MAX_SEQUENCE_BYTES) -> str:
    """The text of a regular file of at most `limit` bytes, opened without blocking: a FIFO, a
    device or a directory is refused at once instead of stalling the caller (an executor thread)
    until someone writes to it. OSError or UnicodeDecodeError naming what is wrong."""
    descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(descriptor, "rb") as file:
        info = os.fstat(file.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise OSError(f"not a regular file ({stat.filemode(info.st_mode)})")
        if info.st_size > limit:
            raise OSError(f"{info.st_size} bytes, more than the {limit} a sequence file may have")
        data = file.read(limit + 1)
    if len(data) > limit:
        raise OSError(f"more than the {limit} bytes a sequence file may have")
    return data.decode("utf-8")


def load_sequence(path: str | Path) -> Sequence:
    """Read a sequence file into dataclasses; SequenceError for unreadable, malformed or mistyped
    files, and for anything but a regular file of at most MAX_SEQUENCE_BYTES (read_bounded)."""
    try:
        text = read_bounded(path)
    except (OSError, UnicodeDecodeError) as error:
        raise SequenceError(f"cannot read sequence file {path}: {error}")
    return parse_sequence(text, f"sequence file {path}")


def parse_sequence(text: str, source: str = "the sequence") -> Sequence:
    """A sequence file's contents (as sent in a request, or read by load_sequence) into dataclasses;
    SequenceError for more than MAX_SEQUENCE_BYTES, malformed or mistyped contents. `source` names
    the contents in the reasons."""
    size = len(text.encode("utf-8", "replace"))
    if size > MAX_SEQUENCE_BYTES:
        raise SequenceError(f"{source} has {size} bytes, more than the {MAX_SEQUENCE_BYTES} a sequence file may have")
    try:
        document = yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as error:
        raise SequenceError(f"{source} is not valid YAML: {error}")
    return sequence_from_document(document)


def load_validated(path: str | Path, known_actuators: Collection[str] | None = None) -> Sequence:
    """Load and validate a sequence file; SequenceError listing every reason when it is refused."""
    return validated(load_sequence(path), known_actuators)


def validated(sequence: Sequence, known_actuators: Collection[str] | None = None) -> Sequence:
    """The sequence if `validate` finds nothing; SequenceError listing every reason otherwise."""
    errors = validate(sequence, known_actuators)
    if errors:
        raise SequenceError(errors)
    return sequence


def sequence_from_document(document: object) -> Sequence:
    """Build a Sequence from the parsed YAML document; SequenceError lists every structural or type problem."""
    if not isinstance(document, Mapping):
        raise SequenceError("a sequence file must be a mapping with the keys 'sequence' and 'checksum'")
    problems = [f"unknown top-level key {key!r}" for key in document if key not in ("sequence", "checksum")]
    content = document.get("sequence")
    if not isinstance(content, Mapping):
        raise SequenceError(problems + ["'sequence' is missing or is not a mapping"])
    declared_checksum = _typed(document, "checksum", str, "a string", "checksum", problems)
    problems += [f"sequence: unknown field {key!r}" for key in content
                 if key not in ("id", "description", "actuators", "steps")]
    sequence_id = _typed(content, "id", str, "a string", "sequence.id", problems)
    description = _typed(content, "description", str, "a string", "sequence.description", problems)
    actuator_sets = _actuator_sets(content.get("actuators"), problems)
    steps = _steps(content.get("steps"), problems)
    if problems:
        raise SequenceError(problems)
    return Sequence(id=sequence_id, description=description or "",
                    actuator_sets=MappingProxyType(actuator_sets), steps=steps,
                    checksum=compute_checksum(content), declared_checksum=declared_checksum)


def _typed(mapping: Mapping, key: str, kind: type | tuple[type, ...], kind_name: str, where: str, problems: list[str]):
    """mapping[key] when it has the expected type, None when absent; a wrong type adds a problem."""
    value = mapping.get(key)
    if value is None or (isinstance(value, kind) and not isinstance(value, bool)):
        return value
    problems.append(f"{where} must be {kind_name}, not {value!r}")
    return None


def _number(mapping: Mapping, key: str, where: str, problems: list[str]) -> float | None:
    """mapping[key] as a float when it is an int or float (not a bool), None when absent."""
    value = _typed(mapping, key, (int, float), "a number", where, problems)
    return None if value is None else float(value)


def _list_of(value: object, kind: type, kind_name: str, where: str, problems: list[str]) -> tuple | None:
    """A YAML list as a tuple when every item has the expected type, None (and a problem) otherwise."""
    if value is None:
        return None
    if not isinstance(value, list) or not all(isinstance(v, kind) and not isinstance(v, bool) for v in value):
        problems.append(f"{where} must be a list of {kind_name}, not {value!r}")
        return None
    return tuple(value)


def _actuator_sets(value: object, problems: list[str]) -> dict[str, tuple[str, ...]]:
    """The `actuators` mapping (set id -> actuator ids)."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        problems.append(f"sequence.actuators must be a mapping of set id to actuator ids, not {value!r}")
        return {}
    sets = {}
    for set_id, members in value.items():
        if not isinstance(set_id, str):
            problems.append(f"sequence.actuators: set id {set_id!r} must be a string")
            continue
        members = _list_of(members, str, "strings", f"sequence.actuators.{set_id}", problems)
        sets[set_id] = members if members is not None else ()
    return sets


def _steps(value: object, problems: list[str]) -> tuple[Step, ...]:
    """The `steps` list."""
    if value is None:
        return ()
    if not isinstance(value, list):
        problems.append(f"sequence.steps must be a list of steps, not {value!r}")
        return ()
    steps = []
    for index, raw in enumerate(value):
        where = f"step {index}"
        if not isinstance(raw, Mapping):
            problems.append(f"{where} must be a mapping, not {raw!r}")
            continue
        allowed = COMMON_STEP_FIELDS + sum(KIND_FIELDS.values(), ())
        problems += [f"{where}: unknown field {key!r}" for key in raw if key not in allowed]
        steps.append(Step(
            index=index,
            id=_typed(raw, "id", str, "a string", f"{where}.id", problems),
            kind=_typed(raw, "kind", str, "a string", f"{where}.kind", problems),
            ack_timeout_s=_number(raw, "ack_timeout_s", f"{where}.ack_timeout_s", problems),
            settle_timeout_s=_number(raw, "settle_timeout_s", f"{where}.settle_timeout_s", problems),
            set_id=_typed(raw, "set", str, "a string", f"{where}.set", problems),
            squares=_list_of(raw.get("squares"), int, "integers", f"{where}.squares", problems),
            rate_rad_s=_number(raw, "rate_rad_s", f"{where}.rate_rad_s", problems),
            tension_n=_number(raw, "tension_n", f"{where}.tension_n", problems),
        ))
    return tuple(steps)


def validate(sequence: Sequence, known_actuators: Collection[str] | None = None) -> list[str]:
    """Every reason the sequencer must refuse this sequence; empty when it may run.

    `known_actuators`, when given, is the system's hairpin actuator inventory: the sequence may
    name no other actuator.
    """
    errors = []
    if not sequence.id:
        errors.append("sequence.id is missing or empty")
    errors += _actuator_errors(sequence.actuator_sets)
    if known_actuators is not None:
        errors += [f"sequence.actuators.{set_id}: unknown actuator {actuator_id!r} (not in the system)"
                   for set_id, members in sequence.actuator_sets.items() for actuator_id in members
                   if actuator_id not in known_actuators]
    if not sequence.steps:
        errors.append("sequence.steps: the sequence has no steps")
    errors += _step_errors(sequence)
    errors += _order_errors(sequence.steps)
    errors += _checksum_errors(sequence)
    return errors


def _actuator_errors(actuator_sets: Mapping[str, tuple[str, ...]]) -> list[str]:
    """Empty sets, blank ids, and actuators listed twice."""
    if not actuator_sets:
        return ["sequence.actuators: no actuator sets"]
    errors, owner = [], {}
    for set_id, members in actuator_sets.items():
        if not set_id:
            errors.append("sequence.actuators: a set id is empty")
        if not members:
            errors.append(f"sequence.actuators.{set_id}: the set has no actuators")
        for actuator_id in members:
            if not actuator_id:
                errors.append(f"sequence.actuators.{set_id}: an actuator id is empty")
            elif actuator_id in owner:
                errors.append(f"sequence.actuators.{set_id}: actuator {actuator_id!r} is already listed "
                              f"in {owner[actuator_id]}")
            else:
                owner[actuator_id] = set_id
    return errors


def _positive_finite(value: float | None, where: str) -> list[str]:
    """Refusal reasons for a required strictly positive, finite number."""
    if value is None:
        return [f"{where} is missing"]
    if not is_finite_number(value) or value <= 0:
        return [f"{where} must be a positive finite number, not {value!r}"]
    return []


def _step_errors(sequence: Sequence) -> list[str]:
    """Per-step field problems, duplicate ids, and sets or squares released twice."""
    errors = []
    seen_ids, released_set_by, released_square_by = {}, {}, {}
    for step in sequence.steps:
        if not step.id:
            errors.append(f"{step.label}: id is missing or empty")
        elif step.id in seen_ids:
            errors.append(f"{step.label}: duplicate step id (also step {seen_ids[step.id]})")
        else:
            seen_ids[step.id] = step.index
        for name in ("ack_timeout_s", "settle_timeout_s"):
            errors += _positive_finite(getattr(step, name), f"{step.label}: {name}")
        if step.kind not in STEP_KINDS:
            errors.append(f"{step.label}: kind {step.kind!r} is not one of {', '.join(STEP_KINDS)}"
                          if step.kind else f"{step.label}: kind is missing")
            continue
        for kind, fields in KIND_FIELDS.items():
            if kind != step.kind:
                errors += [f"{step.label}: field {name!r} does not belong to a {step.kind} step"
                           for name in fields if step.field_value(name) is not None]
        if step.kind == UNCOIL:
            errors += _positive_finite(step.rate_rad_s, f"{step.label}: rate_rad_s")
        elif step.kind == TENSION:
            errors += _positive_finite(step.tension_n, f"{step.label}: tension_n")
        else:
            errors += _release_errors(step, sequence.actuator_sets, released_set_by, released_square_by)
    return errors


def _release_errors(step: Step, actuator_sets: Mapping, released_set_by: dict, released_square_by: dict) -> list[str]:
    """A release step's set (known, not released before) and squares (positive, each released once)."""
    errors = []
    if step.set_id is None:
        errors.append(f"{step.label}: set is missing")
    elif step.set_id not in actuator_sets:
        errors.append(f"{step.label}: unknown set {step.set_id!r} (known: {', '.join(actuator_sets) or 'none'})")
    elif step.set_id in released_set_by:
        errors.append(f"{step.label}: set {step.set_id!r} is already released by {released_set_by[step.set_id]}")
    else:
        released_set_by[step.set_id] = step.label
    if not step.squares:
        errors.append(f"{step.label}: squares is missing or empty")
        return errors
    for square in step.squares:
        if square < 1:
            errors.append(f"{step.label}: square {square} is not valid (squares are numbered from 1, the innermost)")
        elif square in released_square_by:
            errors.append(f"{step.label}: square {square} is already released by {released_square_by[square]}")
        else:
            released_square_by[square] = step.label
    return errors


def _order_errors(steps: tuple[Step, ...]) -> list[str]:
    """Steps must go uncoil, releases, tension, with at most one uncoil and one tension."""
    errors, count = [], {kind: 0 for kind in STEP_KINDS}
    rank_so_far = 0
    for step in steps:
        if step.kind not in STEP_KINDS:
            continue
        count[step.kind] += 1
        if step.kind in (UNCOIL, TENSION) and count[step.kind] == 2:
            errors.append(f"{step.label}: a second {step.kind} step (at most one is allowed)")
        rank = STEP_KINDS.index(step.kind)
        if rank < rank_so_far:
            errors.append(f"{step.label}: a {step.kind} step after a {STEP_KINDS[rank_so_far]} step "
                          f"(the order must be uncoil, releases, tension)")
        rank_so_far = max(rank_so_far, rank)
    return errors


def _checksum_errors(sequence: Sequence) -> list[str]:
    """The file's checksum must be present, well formed and equal to the content's."""
    declared = sequence.declared_checksum
    if declared is None:
        return ["checksum is missing"]
    if not CHECKSUM_PATTERN.match(declared):
        return [f"checksum {declared!r} is not of the form sha256:<64 lowercase hex digits>"]
    if declared != sequence.checksum:
        return [f"checksum mismatch: the file says {declared}, its content hashes to {sequence.checksum}"]
    return []


def write_sequence(path: str | Path, mapping: Mapping) -> Sequence:
    """Write a `sequence` mapping with its checksum, atomically; refuses (SequenceError) an invalid one."""
    content = json.loads(_json(mapping))  # plain lists and dicts in the given order: what a reader will see
    document = {"sequence": content, "checksum": compute_checksum(content)}
    sequence = sequence_from_document(document)
    errors = validate(sequence)
    if errors:
        raise SequenceError(errors)
    text = ("# Deployment sequence, written by deploy_ros.sequencing.write_sequence.\n"
            "# The checksum covers the `sequence` mapping: any edit needs a new checksum.\n"
            + yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=120))
    write_text_atomically(Path(path), text)
    return sequence
