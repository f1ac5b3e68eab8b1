"""`deploy-ros launch [CONFIG]`: start every node as its own process, run the deployment through
the run_deployment action with live progress, print a summary, stop everything. A recorder node
in the configuration records every topic to <run dir>/<run_name>-<UTC start>.mcap.

`--host NAME --keys DIR` starts only the nodes of one host of launcher.hosts, from that host's
keystore (deploy-ros provision); the host with the launcher runs the deployment, the others keep
their nodes up until Ctrl-C/SIGTERM. `--static-peers` and `--discovery-range` let DDS reach the
other machines (a run of every node keeps it on loopback).

Exit status: 0 deployed; 1 not deployed (the reason is printed); 2 bad configuration;
130 / 143 interrupted by SIGINT / SIGTERM (the deployment is aborted to its safe state first).
"""
from __future__ import annotations

from deploy_ros.cli import InputError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "launch", help="start every node, run the deployment with live progress, print a summary",
        description="Start the deployment system (every node its own process, DDS on loopback only), "
                    "run the deployment through /sequencer/run_deployment with live progress (step, fold "
                    "angles, divergence), print a summary and stop every process. Exits 0 once deployed, "
                    "1 with the reason otherwise, 130/143 on Ctrl-C/SIGTERM (after aborting the deployment).")
    parser.add_argument("config", nargs="?", metavar="CONFIG",
                        help="launch configuration: a ROS parameter file with one section per node and a "
                             "'launcher' section (default: config/deploy_ros.yaml, the 1.7 m 3-square "
                             "prototype with mock hardware)")
    parser.add_argument("--run-dir", metavar="DIR",
                        help="directory for the node logs, the run's parameter file, keystore and journal "
                             "(default: a new temporary directory)")
    parser.add_argument("--step-mode", action="store_true",
                        help="confirm every step with /sequencer/confirm_step (overrides launcher.step_mode; "
                             "on the host that runs the deployment)")
    parser.add_argument("--nodes-only", action="store_true",
                        help="start the nodes and keep them running until Ctrl-C/SIGTERM (exit 0) without "
                             "running the deployment: flight software (or ros2 action send_goal) runs it")
    parser.add_argument("--host", metavar="NAME",
                        help="start only the nodes of host NAME of launcher.hosts (the other hosts run theirs); "
                             "the host with the launcher runs the deployment, the others serve until Ctrl-C")
    parser.add_argument("--keys", metavar="DIR",
                        help="with --host: the host's keystore, DIR/<host>/keys of deploy-ros provision")
    parser.add_argument("--static-peers", metavar="ADDR[,ADDR...]",
                        help="with --host: addresses of the other hosts (ROS_STATIC_PEERS); DDS stays on "
                             "loopback otherwise")
    parser.add_argument("--discovery-range", metavar="RANGE",
                        help="with --host: ROS_AUTOMATIC_DISCOVERY_RANGE, LOCALHOST (default) or SUBNET "
                             "(multicast discovery on every network of the machine)")
    parser.set_defaults(func=run)


def discovery(args):
    """The Discovery the options ask for; InputError for one without --host or a bad value."""
    from deploy_ros.launcher.deployment import DISCOVERY_RANGES, Discovery

    if args.host is None:
        for option, value in (("--static-peers", args.static_peers), ("--discovery-range", args.discovery_range)):
            if value is not None:
                raise InputError(option, "only with --host: a run of every node keeps DDS on loopback")
        return Discovery()
    scope = (args.discovery_range or DISCOVERY_RANGES[0]).upper()
    if scope not in DISCOVERY_RANGES:
        raise InputError("--discovery-range", f"{args.discovery_range!r} is not one of {', '.join(DISCOVERY_RANGES)}")
    peers = () if args.static_peers is None else tuple(peer.strip() for peer in args.static_peers.split(","))
    if any(not peer or any(c.isspace() or c == ";" for c in peer) for peer in peers):
        raise InputError("--static-peers", f"{args.static_peers!r} is not a comma-separated list of addresses")
    return Discovery(scope, peers)


def run(args) -> int:
    from deploy_ros.launcher.config import DEFAULT_CONFIG, LaunchConfigError
    from deploy_ros.launcher.deployment import HostError, RunDirectoryError, launch, prepare_run

    found = discovery(args)
    try:
        prepared = prepare_run(args.config or DEFAULT_CONFIG, args.run_dir, args.host, args.keys)
    except LaunchConfigError as error:
        raise InputError("CONFIG", str(error)) from None
    except HostError as error:
        raise InputError(error.option, str(error)) from None
    except RunDirectoryError as error:
        raise InputError("--run-dir", str(error)) from None
    return launch(prepared, args.step_mode, args.nodes_only, found)
