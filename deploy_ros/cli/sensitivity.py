"""`deploy-ros sensitivity`: how far the configured scheme's clearance margin, its interference,
the planner's choice and each latch time (or stall, or path invalid under the retractor's pull)
move over the plausible range of what the design leaves open: the as-built section and hairpin
placement, mounting, cords, materials and a ground test's offload, drag and retractor."""
from __future__ import annotations

import json
from pathlib import Path

from deploy_ros.cli import InputError
from deploy_ros.dynamics.scenes import DEFAULT_SCENES, load_scenes
from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, structure_section
from deploy_ros.kinematics.strip import GeometryError
from deploy_ros.planning.limits import PlanningLimits


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sensitivity", help="tornado and Monte-Carlo spread of the configured design's figures over every "
                            "uncertain input's range, in flight and in a ground test",
        description="Keep the structure file's design (squares, gaps, widths, fold locations, scheme) and vary what "
                    "it leaves open within its documented range: the TRAC section, each square's hairpin placement, "
                    "the attachment's mounting, the cords' tolerance, the material properties and a ground test's "
                    "offload, drag and retractor; one at a time (tornado) and all at once (Monte-Carlo). Print the "
                    "least clearance margin and the interference probability of the configured scheme, the "
                    "planner's choice, each release's latch spread over the draws that latch with its stalls and "
                    "paths invalid under the retractor's pull, in flight, in a ground test and in a ground test "
                    "with the retractor slack, at the level the scene table gives the monitor's envelope there, "
                    "and the latch-time factors that envelope could take.")
    parser.add_argument("--structure", type=Path, default=DEFAULT_STRUCTURE,
                        help=f"structure parameter file with structure and planning sections (default {DEFAULT_STRUCTURE.name})")
    parser.add_argument("--scenes", type=Path, default=DEFAULT_SCENES,
                        help=f"scene file whose envelope scenes give the levels (default {DEFAULT_SCENES.name})")
    parser.add_argument("--level", default="",
                        help="fidelity level of every latch time: nominal-path, one-dof or reference (default: the "
                             "scene table's for the envelope in each environment)")
    parser.add_argument("--samples", type=int, default=200, help="Monte-Carlo draws (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    parser.add_argument("--inputs", help="comma-separated inputs to vary (default: every input)")
    parser.add_argument("--out", type=Path, help="directory for sensitivity.json, tornado.png and spread.png (created)")
    parser.add_argument("--json", action="store_true", help="print the JSON document instead of the summary")
    parser.set_defaults(func=run)


def run(args) -> int:
    from deploy_ros.benchmark.sensitivity import Design, run_study, study_scenes, summary
    from deploy_ros.benchmark.sensitivity_charts import write_study

    try:
        section = structure_section(args.structure)
        if "planning" not in section:
            raise GeometryError(f"{args.structure} has no planning section")
        design = Design(section["structure"], section["planning"])
        PlanningLimits.from_parameters(design.planning)
        design.module.check_scheme(design.scheme)
    except GeometryError as error:
        raise InputError("--structure", str(error)) from None
    try:
        table = load_scenes(args.scenes)
    except ValueError as error:
        raise InputError("--scenes", str(error)) from None
    try:
        scenes = study_scenes(table, args.level or None)
    except ValueError as error:  # an unknown level, or a table without an envelope scene
        raise InputError("--level" if str(error).startswith("unknown level") else "--scenes", str(error)) from None
    varied = tuple(name.strip() for name in args.inputs.split(",") if name.strip()) if args.inputs else None
    try:
        study = run_study(design, scenes, args.samples, args.seed, varied)
    except ValueError as error:
        option = next((o for o, word in (("--inputs", "inputs"), ("--samples", "samples")) if word in str(error)),
                      "--structure")
        raise InputError(option, str(error)) from None
    print(json.dumps(study, indent=2) if args.json else summary(study))
    if args.out is not None:
        for path in write_study(study, args.out):
            if not args.json:
                print(path)
    return 0
