"""`deploy-ros launch [CONFIG]`: start every node as its own process, run the deployment through
the run_deployment action with live progress, print a summary, stop everything. A recorder node
in the configuration records every topic to <run dir>/<run_name>-<UTC start>.mcap.

Exit status: 0 deployed; 1 not deployed (the reason is printed); 2 bad configuration;
130 / 143 interrupted by SIGINT / SIGTERM (the deployment is aborted to its safe state first).
"""
from __future__ import annotations

import os
import signal
import sys
import tempfile
import textwrap
from pathlib import Path

from deploy_ros.cli import InputError

EXIT_DEPLOYED, EXIT_NOT_DEPLOYED = 0, 1
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}
LOCALHOST_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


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


def _sequence(config):
    """The sequencer's sequence file, or None if it cannot be read (the sequencer then refuses it
    and the launcher reports the sequencer's reason)."""
    from deploy_ros.sequencing import DEFAULT_SEQUENCE, SequenceError, load_sequence

    sequencer = config.nodes_of("sequencer")[0].name
    try:
        return load_sequence(config.parameter(sequencer, "sequence_file") or str(DEFAULT_SEQUENCE))
    except SequenceError:
        return None


def _recording_path(config, run_dir: Path) -> Path | None:
    """<run dir>/<run_name>-<UTC now>.mcap for the recorder node, None without one."""
    from datetime import datetime, timezone

    from deploy_ros.recording.writer import run_file_path

    recorders = config.nodes_of("recorder")
    if not recorders:
        return None
    try:
        return run_file_path(run_dir, config.parameter(recorders[0].name, "run_name") or "run",
                             datetime.now(timezone.utc))
    except ValueError as error:
        raise InputError("CONFIG", f"{recorders[0].name}.run_name: {error}") from None


def _serve(session, display, supervise, signals) -> int:
    """--nodes-only: keep the nodes running, report child exits, until a signal (exit 0)."""
    display.line("nodes started; run the deployment through /sequencer/run_deployment; Ctrl-C stops them")
    while not signals:
        session.executor.spin_once(timeout_sec=0.1)
        supervise()
    display.line("stopping the nodes")
    return 0


def run(args) -> int:
    from deploy_ros.launcher.config import (
        DEFAULT_CONFIG, LaunchConfigError, create_run_keystore, load_launch_config, node_command,
        write_run_parameters)
    from deploy_ros.launcher.operator import run_operator_key
    from deploy_ros.launcher.processes import ProcessGroup
    from deploy_ros.launcher.progress import Display, Outcome, summary

    path = args.config or str(DEFAULT_CONFIG)
    try:
        config = load_launch_config(path)
    except LaunchConfigError as error:
        raise InputError("CONFIG", str(error)) from None
    if args.run_dir:
        run_dir = Path(args.run_dir).resolve()
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise InputError("--run-dir", f"cannot create {run_dir}: {error.strerror}") from None
        if any(run_dir.iterdir()):
            raise InputError("--run-dir", f"{run_dir} is not empty (a run needs a fresh journal)")
    else:
        run_dir = Path(tempfile.mkdtemp(prefix="deploy-ros-run-"))
    keystore = create_run_keystore(config, run_dir)
    recording = _recording_path(config, run_dir)
    parameters = write_run_parameters(config, run_dir, keystore, recording)
    os.environ.update(LOCALHOST_ENV)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    sequence = _sequence(config)
    actuator_ids = [] if sequence is None else [a for members in sequence.actuator_sets.values() for a in members]

    display = Display(sys.stdout, sys.stdout.isatty())
    signals = []
    previous = {signum: signal.signal(signum, lambda signum, frame: signals.append(signum))
                for signum in EXIT_SIGNAL}
    group = ProcessGroup(run_dir)
    sequencer_names = {spec.name for spec in config.nodes_of("sequencer")}
    deployment_started = []

    def supervise() -> str | None:
        for child in group.newly_exited():
            if args.nodes_only:
                display.line(f"process {child.name} (pid {child.pid}) exited with code {child.poll()}")
                continue
            display.line(f"process {child.name} (pid {child.pid}) exited with code {child.poll()}; "
                         f"last log lines:\n{child.log_tail(8)}")
            if child.name in sequencer_names:
                return f"the sequencer process exited with code {child.poll()}"
            if not deployment_started:
                return f"process {child.name} exited with code {child.poll()} before the deployment started"
        return None

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from deploy_ros.launcher.session import DeploymentSession
    from deploy_ros.security.keys import Keystore

    print(f"deploy-ros launch: {config.path} -> run directory {run_dir}; ROS_DOMAIN_ID "
          f"{os.environ.get('ROS_DOMAIN_ID', '0')}, discovery LOCALHOST", flush=True)
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    session = None
    try:
        for spec in config.nodes:
            command = node_command(spec, [config.structure_file, parameters], sys.executable)
            child = group.start(spec.name, command, env)
            display.line(f"started {spec.name} ({spec.executable}) pid {child.pid}")
        session = DeploymentSession(context, display, None if sequence is None else sequence.checksum,
                                    keystore=None if keystore is None else Keystore.load(keystore),
                                    operator_key=run_operator_key(run_dir))
        if args.nodes_only:
            return _serve(session, display, supervise, signals)
        problem = session.wait_ready(actuator_ids, config.startup_timeout_s, supervise, lambda: bool(signals),
                                     [spec.name for spec in config.nodes_of("recorder")])
        if problem:
            outcome = Outcome(False, problem, session.elapsed(), session.sequence_id,
                              step_count=session.progress.step_count)
            display.finish()
        else:
            display.line(f"[{session.elapsed():6.1f} s] every node is up")
            deployment_started.append(True)
            outcome = session.run(args.step_mode or config.step_mode, config.run_timeout_s, config.hold_timeout_s,
                                  config.resume_stale_after_s, supervise, lambda: bool(signals))
            if not outcome.deployed:  # a second signal cuts the wait short
                session.wait_coil_at_rest(config.rest_timeout_s, lambda: len(signals) > 1)
    finally:
        if session is not None:
            session.close()
        codes = group.stop_all()
        context.try_shutdown()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    outcome = Outcome(**{**outcome.__dict__, "run_dir": str(run_dir)})
    print(summary(outcome, session.progress, session.step_names), flush=True)
    if session.states_refused:
        print(f"  sequence states refused and not shown: {session.states_refused} (of another sequence, "
              f"out of order, stamped ahead or malformed)", flush=True)
    for topic, count in sorted(session.refused.items()):
        print(f"  {topic}: {count} messages not shown (not signed by their sender, replayed or stale)", flush=True)
    if recording is not None:
        print(f"  recording: {recording} (deploy-ros report {recording})", flush=True)
    unclean = {name: code for name, code in codes.items() if code not in (0, None)}
    if unclean:
        print(f"  processes that did not exit cleanly: {unclean}", flush=True)
        for name in unclean:
            child = group.get(name)
            if not child.reported_exit:  # exits during the run were shown with their log already
                print(f"  last log lines of {name}:\n" + textwrap.indent(child.log_tail(12), "    "), flush=True)
    if signals:
        return EXIT_SIGNAL[signals[0]]
    return EXIT_DEPLOYED if outcome.deployed else EXIT_NOT_DEPLOYED
