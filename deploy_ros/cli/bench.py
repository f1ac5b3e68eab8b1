"""`deploy-ros bench`: speed against accuracy of every predictor method, where each fails, and the
fidelity each scene needs, measured in one run on the same inputs."""
from __future__ import annotations

import json
from pathlib import Path

from deploy_ros.cli import InputError
from deploy_ros.cli.structure_option import add_structure_option, load_structure_option
from deploy_ros.dynamics.scenes import DEFAULT_SCENES, load_scenes
from deploy_ros.model.validation import is_finite_number


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench", help="time and error of every kinematics and dynamics method, stability map, fidelity per scene",
        description="Measure every method against a high-precision reference and the fsolve baseline on the "
                    "same inputs; print a table (or JSON) and optionally write it with PNG charts.")
    parser.add_argument("--json", action="store_true", help="print the JSON document instead of the table")
    parser.add_argument("--out", type=Path, help="directory for bench.json, bench.txt and the PNG charts (created)")
    add_structure_option(parser)
    parser.add_argument("--scenes", type=Path, default=DEFAULT_SCENES,
                        help=f"scene file (default {DEFAULT_SCENES.name})")
    parser.add_argument("--samples", type=int, default=128, help="even strip rotations per square (default 128)")
    parser.add_argument("--map-samples", type=int, default=41, help="even rotations on the stability map (default 41)")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats of each fidelity level (default 3)")
    parser.add_argument("--timing-budget", type=float, default=0.1,
                        help="seconds one timed call may take: sizes the batches (default 0.1)")
    parser.set_defaults(func=run)


def run(args) -> int:
    from deploy_ros.benchmark.report import BenchSettings, as_json, format_report, run_bench, write_outputs

    module, scheme = load_structure_option(args)
    try:
        scenes = load_scenes(args.scenes)
    except ValueError as error:
        raise InputError("--scenes", str(error)) from None
    for name in ("samples", "map_samples", "repeats"):
        if getattr(args, name) < 1:
            raise InputError(f"--{name.replace('_', '-')}", f"must be >= 1, got {getattr(args, name)}")
    if not (is_finite_number(args.timing_budget) and args.timing_budget > 0):
        raise InputError("--timing-budget", f"must be a number of seconds > 0, got {args.timing_budget}")
    settings = BenchSettings(args.samples, args.map_samples, args.repeats, args.timing_budget)
    bench = run_bench(module, scheme, scenes, settings)
    document = as_json(bench)
    print(json.dumps(document, indent=2) if args.json else format_report(document))
    if args.out is not None:
        for path in write_outputs(bench, document, args.out):
            if not args.json:
                print(path)
    return 0
