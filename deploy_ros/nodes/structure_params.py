"""The shared `structure.*`, `planning.*` and `sequence_file` parameters: declared in a node's
__init__, read into the structure, limits, sequence and the predictor's timeline in its configure."""
from __future__ import annotations

from dataclasses import fields

from deploy_ros.dynamics.environment import environment
from deploy_ros.dynamics.levels import check_level, level_timing
from deploy_ros.dynamics.scenes import scene_for
from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, module_from_parameters, structure_section
from deploy_ros.kinematics.module import Module
from deploy_ros.nodes.common import declare, value
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated

PLANNING_LIMITS = {f.name for f in fields(PlanningLimits)}


def _section_defaults(section: str, names=None) -> dict:
    """The `<section>.*` defaults of config/prototype_1p7m.yaml (those in `names`, or all)."""
    return {key: default for key, default in structure_section(DEFAULT_STRUCTURE)[section].items()
            if names is None or key in names}


def _read_section(node, section: str, names=None) -> dict:
    return {key: value(node, f"{section}.{key}") for key in _section_defaults(section, names)}


def declare_module(node) -> None:
    """Declare structure.* (defaults from config/prototype_1p7m.yaml)."""
    for key, default in _section_defaults("structure").items():
        declare(node, f"structure.{key}", default, "see config/prototype_1p7m.yaml")


def read_module(node) -> Module:
    """The structure of the node's structure.* parameters; GeometryError with the reason."""
    return module_from_parameters(_read_section(node, "structure"))


def declare_limits(node) -> None:
    """Declare planning.* (the design limits a release scheme is judged against, as `deploy-ros plan` does)."""
    for key, default in _section_defaults("planning", PLANNING_LIMITS).items():
        declare(node, f"planning.{key}", default, "see config/prototype_1p7m.yaml")


def read_limits(node) -> PlanningLimits:
    """The design limits of the node's planning.* parameters; GeometryError with the reason."""
    return PlanningLimits.from_parameters(_read_section(node, "planning", PLANNING_LIMITS))


def declare_structure(node) -> None:
    """Declare structure.* and sequence_file (string): the predictor, the monitor and the mock
    plant declare the same ones, so that one parameter file gives them the same geometry and sequence."""
    declare_module(node)
    declare(node, "sequence_file", str(DEFAULT_SEQUENCE), "deployment sequence file")


def read_structure(node):
    """(module, sequence) from the node's parameters; raises with the reason when they are invalid."""
    return read_module(node), load_validated(value(node, "sequence_file"))


def declare_timeline(node, release_duration_default: float = 2.0) -> None:
    """declare_structure's, plus release_duration_s (float, nominal duration of a release's snap:
    the nominal-path level's), environment (string, "flight" or "ground": where the release
    happens), level and envelope_level (string, "": the level config/scenes.yaml gives the
    predictor's stream and its envelope in that environment; or a level of
    deploy_ros.dynamics.levels to override it)."""
    declare_structure(node)
    declare(node, "release_duration_s", release_duration_default, "nominal duration of a release's snap, s")
    declare(node, "environment", "flight", "flight or ground: the scene table row the levels come from")
    declare(node, "level", "", "stream's level; empty: the scene table's for the predictor")
    declare(node, "envelope_level", "", "envelope's level; empty: the scene table's for the envelope")


def read_timeline(node):
    """The predictor's (timeline, sequence, envelope timing) from the parameters of declare_timeline:
    the timeline at the stream's level, the envelope's timing at its own (the same profile when
    the levels agree)."""
    module, sequence = read_structure(node)
    where = environment(value(node, "environment"))
    stream = check_level(value(node, "level") or scene_for("predictor", where.name).level)
    envelope = check_level(value(node, "envelope_level") or scene_for("envelope", where.name).level)
    timeline = DeploymentTimeline(module, sequence.steps, value(node, "release_duration_s"), stream, where)
    envelope_timing = timeline.timing if envelope == stream else level_timing(
        envelope, module, timeline.scheme, environment=where, release_duration_s=timeline.release_duration_s)
    return timeline, sequence, envelope_timing
