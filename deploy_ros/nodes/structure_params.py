"""Declare the shared `structure.*` and `sequence_file` parameters and build the plan from them."""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor

from deploy_ros.kinematics.config import DEFAULT_STRUCTURE, module_from_parameters, structure_parameters
from deploy_ros.prediction.plan import DeploymentPlan
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated


def declare_plan(node, release_duration_default: float = 2.0):
    """(plan, sequence) from the node's parameters; raises with the reason when they are invalid.

    Parameters: structure.* (see config/prototype_1p7m.yaml; defaults from it), sequence_file
    (string), release_duration_s (float, nominal duration of a release's snap), timing (string,
    "nominal": smoothstep over release_duration_s; "dynamics": the reduced-order dynamics of
    deploy_ros.dynamics, nominal material properties). The predictor and the mock plant declare
    the same ones, so that one parameter file makes them agree.
    """
    defaults = structure_parameters(DEFAULT_STRUCTURE)
    params = {}
    for key, value in defaults.items():
        params[key] = node.declare_parameter(f"structure.{key}", value,
                                             ParameterDescriptor(description="see config/prototype_1p7m.yaml")).value
    sequence_file = node.declare_parameter("sequence_file", str(DEFAULT_SEQUENCE)).value
    duration = node.declare_parameter("release_duration_s", release_duration_default).value
    timing = node.declare_parameter("timing", "nominal").value
    sequence = load_validated(sequence_file)
    module = module_from_parameters(params)
    return DeploymentPlan(module, sequence.steps, duration, timing), sequence
