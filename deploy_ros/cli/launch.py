"""`deploy-ros launch [CONFIG]`: start every node as its own process, run the deployment through
the run_deployment action with live progress, print a summary, stop everything. A recorder node
in the configuration records every topic to <run dir>/<run_name>-<UTC start>.mcap.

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
                        help="confirm every step with /sequencer/confirm_step (overrides launcher.step_mode)")
    parser.add_argument("--nodes-only", action="store_true",
                        help="start the nodes and keep them running until Ctrl-C/SIGTERM (exit 0) without "
                             "running the deployment: flight software (or ros2 action send_goal) runs it")
    parser.set_defaults(func=run)


def run(args) -> int:
    from deploy_ros.launcher.config import DEFAULT_CONFIG, LaunchConfigError
    from deploy_ros.launcher.deployment import RunDirectoryError, launch, prepare_run

    try:
        prepared = prepare_run(args.config or DEFAULT_CONFIG, args.run_dir)
    except LaunchConfigError as error:
        raise InputError("CONFIG", str(error)) from None
    except RunDirectoryError as error:
        raise InputError("--run-dir", str(error)) from None
    return launch(prepared, args.step_mode, args.nodes_only)
