"""Whether a release order is one the planner admits for a structure: the same judgement
`deploy-ros plan` makes (schemes.evaluate_scheme), applied to the release groups of a sequence
to be run (Sequence.release_groups)."""
from __future__ import annotations

from ..kinematics.module import Module
from ..kinematics.strip import GeometryError
from .limits import PlanningLimits
from .schemes import evaluate_scheme


def release_order_problems(groups, module: Module, limits: PlanningLimits) -> list[str]:
    """Why the planner refuses the release order `groups` (the squares of each release step)
    for `module` under `limits` (empty when it admits it): the scheme's violations, or why it is
    not a scheme of this structure."""
    try:
        report = evaluate_scheme(module, groups, limits)
    except GeometryError as error:
        return [f"the release steps do not fit the {module.n}-square structure: {error}"]
    return [f"release order {report.text} is inadmissible for the structure: {violation}"
            for violation in report.violations]
