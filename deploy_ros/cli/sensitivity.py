"""`deploy-ros sensitivity`: how far the configured scheme's clearance margin, its interference,
the planner's choice and each latch time (or stall) move over the plausible range of what the
design leaves open: the as-built section and hairpin placement, mounting, cords, materials."""
from __future__ import annotations

import json
from pathlib import Path

from deploy_ros.cli import InputError
from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, structure_section
from deploy_ros.kinematics.strip import GeometryError
from deploy_ros.planning.limits import PlanningLimits


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sensitivity", help="tornado and Monte-Carlo spread of the configured design's figures over every "
                            "uncertain input's range",
        description="Keep the structure file's design (squares, gaps, widths, fold locations, scheme) and vary what "
                    "it leaves open within its documented range: the TRAC section, each square's hairpin placement, "
                    "the attachment's mounting, the cords' tolerance and the material properties; one at a time "
                    "(tornado) and all at once (Monte-Carlo). Print the least clearance margin and the interference "
                    "probability of the configured scheme, the planner's choice, each release's latch spread over the "
                    "draws that latch with its stalls, and the latch-time factors the monitor's envelope could take.")
    parser.add_argument("--structure", type=Path, default=DEFAULT_STRUCTURE,
                        help=f"structure parameter file with structure and planning sections (default {DEFAULT_STRUCTURE.name})")
    parser.add_argument("--level", default="reference",
                        help="fidelity level of the latch times: nominal-path, one-dof or reference (default; "
                             "see deploy-ros bench)")
    parser.add_argument("--samples", type=int, default=200, help="Monte-Carlo draws (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    parser.add_argument("--inputs", help="comma-separated inputs to vary (default: every input)")
    parser.add_argument("--out", type=Path, help="directory for sensitivity.json, tornado.png and spread.png (created)")
    parser.add_argument("--json", action="store_true", help="print the JSON document instead of the summary")
    parser.set_defaults(func=run)


def run(args) -> int:
    from deploy_ros.benchmark.sensitivity import Design, run_study, summary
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
    varied = tuple(name.strip() for name in args.inputs.split(",") if name.strip()) if args.inputs else None
    try:
        study = run_study(design, args.level, args.samples, args.seed, varied)
    except ValueError as error:
        option = next((o for o, word in (("--inputs", "inputs"), ("--level", "level"), ("--samples", "samples"))
                       if word in str(error)), "--structure")
        raise InputError(option, str(error)) from None
    print(json.dumps(study, indent=2) if args.json else summary(study))
    if args.out is not None:
        for path in write_study(study, args.out):
            if not args.json:
                print(path)
    return 0
