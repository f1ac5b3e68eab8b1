"""`deploy-ros figures OUTDIR`: PNG charts reproducing the paper's kinematic figures."""
from __future__ import annotations

from pathlib import Path

from deploy_ros.cli.structure_option import add_structure_option, load_structure_option


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "figures", help="write the paper's kinematic charts (Figs. 6, 8, 10, 11b, 11c, 12) as PNG",
        description="Reproduce the paper's kinematic figures from the model for a structure file.")
    parser.add_argument("outdir", type=Path, help="directory for the PNG files (created)")
    add_structure_option(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    module, scheme = load_structure_option(args)
    from deploy_ros.plotting.paper_figures import write_all

    for path in write_all(module, scheme, args.outdir):
        print(path)
    return 0
