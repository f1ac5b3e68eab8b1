"""`deploy-ros SUBCOMMAND ...`: dispatch to the subcommand modules of deploy_ros.cli.

To add a subcommand, write deploy_ros/cli/<name>.py with ``register(subparsers)`` and add
its module name to SUBCOMMANDS. A listed module that fails to import is an error, never
skipped.
"""

import argparse
import importlib
import sys

from deploy_ros.cli import InputError

# One line per subcommand module in deploy_ros/cli/, in the order shown by --help.
SUBCOMMANDS = (
    "interfaces",
    "predict",
    "figures",
    "plan",
    "launch",
    "provision",
    "report",
    "evaluate_monitor",
    "bench",
    "soak",
    "sensitivity",
)

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="deploy-ros",
        description="Staged deployment of an ultra-thin shell structure over ROS 2.")
    subparsers = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", required=True)
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"deploy_ros.cli.{name}")
        module.register(subparsers)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 with a message naming the argument on bad syntax
    try:
        return int(args.func(args) or 0)
    except InputError as error:
        print(f"deploy-ros {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
