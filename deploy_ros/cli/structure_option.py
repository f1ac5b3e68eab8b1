"""The `--structure` option shared by the subcommands that build the kinematic model."""
from __future__ import annotations

from pathlib import Path

from deploy_ros.cli import InputError
from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, load_structure
from deploy_ros.kinematics.strip import GeometryError


def add_structure_option(parser) -> None:
    """Add `--structure FILE` (default: the package's structure parameter file)."""
    parser.add_argument("--structure", type=Path, default=DEFAULT_STRUCTURE,
                        help=f"structure parameter file (default {DEFAULT_STRUCTURE.name})")


def load_structure_option(args):
    """(module, scheme) of `args.structure`; InputError naming --structure if it is unusable."""
    try:
        return load_structure(args.structure)
    except GeometryError as error:
        raise InputError("--structure", str(error)) from None
