"""Declare the shared `structure.*`, `planning.*` and `sequence_file` parameters, and the
predictor's timeline from them."""
from __future__ import annotations

from dataclasses import fields

from rcl_interfaces.msg import ParameterDescriptor

from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, module_from_parameters, structure_section
from deploy_ros.kinematics.module import Module
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated


def _declare_section(node, section: str, names=None) -> dict:
    """The node's `<section>.*` parameters (those in `names`, or all), defaults from config/prototype_1p7m.yaml."""
    defaults = structure_section(DEFAULT_STRUCTURE)[section]
    description = ParameterDescriptor(description="see config/prototype_1p7m.yaml")
    return {key: node.declare_parameter(f"{section}.{key}", value, description).value
            for key, value in defaults.items() if names is None or key in names}


def declare_module(node) -> Module:
    """The structure of the node's structure.* parameters; GeometryError with the reason."""
    return module_from_parameters(_declare_section(node, "structure"))


def declare_limits(node) -> PlanningLimits:
    """The design limits of the node's planning.* parameters (the ones a release scheme is judged
    against, as `deploy-ros plan` does); GeometryError with the reason."""
    return PlanningLimits.from_parameters(_declare_section(node, "planning", {f.name for f in fields(PlanningLimits)}))


def declare_structure(node):
    """(module, sequence) from the node's parameters; raises with the reason when they are invalid.

    Parameters: structure.* (see config/prototype_1p7m.yaml; defaults from it), sequence_file
    (string). The predictor and the mock plant declare the same ones, so that one parameter
    file gives them the same geometry and sequence.
    """
    module = declare_module(node)
    sequence_file = node.declare_parameter("sequence_file", str(DEFAULT_SEQUENCE)).value
    return module, load_validated(sequence_file)


def declare_timeline(node, release_duration_default: float = 2.0):
    """The predictor's (timeline, sequence): declare_structure's, plus release_duration_s (float,
    nominal duration of a release's snap) and timing (string, "nominal": smoothstep over
    release_duration_s; "dynamics": the reduced-order dynamics of deploy_ros.dynamics, nominal
    material properties)."""
    module, sequence = declare_structure(node)
    duration = node.declare_parameter("release_duration_s", release_duration_default).value
    timing = node.declare_parameter("timing", "nominal").value
    return DeploymentTimeline(module, sequence.steps, duration, timing), sequence
