"""Declare the shared `structure.*` and `sequence_file` parameters, and the predictor's plan from them."""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor

from deploy_ros.kinematics.config import DEFAULT_STRUCTURE, module_from_parameters, structure_parameters
from deploy_ros.prediction.plan import DeploymentPlan
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated


def declare_structure(node):
    """(module, sequence) from the node's parameters; raises with the reason when they are invalid.

    Parameters: structure.* (see config/prototype_1p7m.yaml; defaults from it), sequence_file
    (string). The predictor and the mock plant declare the same ones, so that one parameter
    file gives them the same geometry and sequence.
    """
    defaults = structure_parameters(DEFAULT_STRUCTURE)
    params = {}
    for key, value in defaults.items():
        params[key] = node.declare_parameter(f"structure.{key}", value,
                                             ParameterDescriptor(description="see config/prototype_1p7m.yaml")).value
    sequence_file = node.declare_parameter("sequence_file", str(DEFAULT_SEQUENCE)).value
    sequence = load_validated(sequence_file)
    return module_from_parameters(params), sequence


def declare_plan(node, release_duration_default: float = 2.0):
    """The predictor's (plan, sequence): declare_structure's, plus release_duration_s (float,
    nominal duration of a release's snap) and timing (string, "nominal": smoothstep over
    release_duration_s; "dynamics": the reduced-order dynamics of deploy_ros.dynamics, nominal
    material properties)."""
    module, sequence = declare_structure(node)
    duration = node.declare_parameter("release_duration_s", release_duration_default).value
    timing = node.declare_parameter("timing", "nominal").value
    return DeploymentPlan(module, sequence.steps, duration, timing), sequence
