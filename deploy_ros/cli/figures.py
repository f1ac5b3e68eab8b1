"""`deploy-ros figures OUTDIR`: PNG charts reproducing the paper's kinematic figures."""
from __future__ import annotations

from pathlib import Path

from deploy_ros.cli import InputError
from deploy_ros.cli.structure_option import add_structure_option, load_structure_option


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "figures", help="write the paper's kinematic charts (Figs. 6, 8, 10, 11b, 11c, 12) as PNG",
        description="Reproduce the paper's kinematic figures from the model for a structure file; Fig. 12's "
                    "releases at the level config/scenes.yaml gives the figures (or --level).")
    parser.add_argument("outdir", type=Path, help="directory for the PNG files (created)")
    parser.add_argument("--level", help="level of Fig. 12's releases (default: the scene table's for figures)")
    add_structure_option(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    from deploy_ros.dynamics.levels import check_level, predict
    from deploy_ros.dynamics.scenes import scene_for
    from deploy_ros.plotting.paper_figures import ReleaseFrames, write_all

    module, scheme = load_structure_option(args)
    scene = scene_for("figures")
    try:
        level = check_level(args.level or scene.level)
    except ValueError as error:
        raise InputError("--level", str(error)) from None
    steps = predict(level, module, scheme, environment=scene.environment)
    frames = ReleaseFrames(tuple(step.at_mean_progress([0.5])[0] for step in steps),
                           tuple(step.progress(step.duration_s) for step in steps), f"{level}, {scene.environment.label}")
    for path in write_all(module, scheme, args.outdir, frames):
        print(path)
    return 0
