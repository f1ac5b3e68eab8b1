"""Whether a sequence's release order is one the planner admits for a structure: the same
judgement `deploy-ros plan` makes (schemes.evaluate_scheme), applied to a sequence to be run."""
from __future__ import annotations

from ..kinematics.module import Module
from ..kinematics.strip import GeometryError
from ..sequencing.sequence import RELEASE, Sequence
from .limits import PlanningLimits
from .schemes import evaluate_scheme


def release_groups(sequence: Sequence) -> tuple[tuple[int, ...], ...]:
    """The squares of each release step, in the sequence's order (the scheme it runs)."""
    return tuple(tuple(step.squares or ()) for step in sequence.steps if step.kind == RELEASE)


def release_order_problems(sequence: Sequence, module: Module, limits: PlanningLimits) -> list[str]:
    """Why the planner refuses the sequence's release order for `module` under `limits` (empty
    when it admits it): the scheme's violations, or why it is not a scheme of this structure."""
    try:
        report = evaluate_scheme(module, release_groups(sequence), limits)
    except GeometryError as error:
        return [f"the release steps do not fit the {module.n}-square structure: {error}"]
    return [f"release order {report.text} is inadmissible for the structure: {violation}"
            for violation in report.violations]
