"""One run of `deploy-ros launch`: prepare the run directory (parameters, keystore, recording path),
start every node, or one host's, under the process supervisor, wait until the system is ready, run
the deployment as its operator with the live display (or, nodes only or on a host that does not run
the deployment, keep the nodes up until a signal), print the summary and stop everything. Plain
values in, the exit status out.
"""
from __future__ import annotations

import os
import signal
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from deploy_ros.launcher.config import (
    Host, LaunchConfig, LaunchConfigError, NodeSpec, create_run_keystore, host_principals, load_launch_config,
    node_command, write_run_parameters)
from deploy_ros.launcher.display import Display, Outcome, summary
from deploy_ros.launcher.processes import ProcessGroup
from deploy_ros.recording.writer import run_file_path
from deploy_ros.security.keys import OPERATOR, KeyFileError, Keystore
from deploy_ros.sequencing import DEFAULT_SEQUENCE, Sequence, SequenceError, load_sequence

EXIT_DEPLOYED, EXIT_NOT_DEPLOYED = 0, 1
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET")
"""The ROS_AUTOMATIC_DISCOVERY_RANGE a run may take: loopback (the default), or the subnet (multicast)."""


class RunDirectoryError(ValueError):
    """A run directory that cannot be used (not creatable, or not empty)."""


class HostError(ValueError):
    """--host or --keys that cannot be used with the configuration; `option` names which."""

    def __init__(self, option: str, message: str):
        super().__init__(message)
        self.option = option


@dataclass(frozen=True)
class Discovery:
    """How a run's nodes find the others, as ROS 2 reads it: ROS_AUTOMATIC_DISCOVERY_RANGE and
    ROS_STATIC_PEERS, the addresses of other machines, which a LOCALHOST range still reaches."""

    range: str = "LOCALHOST"
    static_peers: tuple[str, ...] = ()

    def environment(self) -> dict[str, str]:
        env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": self.range}
        if self.static_peers:
            env["ROS_STATIC_PEERS"] = ";".join(self.static_peers)
        return env

    def __str__(self) -> str:
        return self.range + (f", static peers {';'.join(self.static_peers)}" if self.static_peers else "")


@dataclass(frozen=True)
class PreparedRun:
    """A run directory made ready for the nodes: the configuration, its parameter file and keystore;
    `host` None: every node of the configuration, on this machine, from the run's own keystore."""

    config: LaunchConfig
    run_dir: Path
    parameters: Path
    keystore: Path | None
    recording: Path | None
    sequence: Sequence | None
    host: Host | None = None

    @property
    def nodes(self) -> tuple[NodeSpec, ...]:
        """The node processes this run starts."""
        return self.config.nodes if self.host is None else self.host.nodes

    @property
    def runs_deployment(self) -> bool:
        """Whether this run is the deployment's operator (sends the goal and follows it)."""
        return self.host is None or self.host.operator


def sequencer_sequence(config: LaunchConfig) -> Sequence | None:
    """The sequencer's sequence file, or None if it cannot be read (the sequencer then refuses it
    and the launcher reports the sequencer's reason)."""
    sequencer = config.nodes_of("sequencer")[0].name
    try:
        return load_sequence(config.parameter(sequencer, "sequence_file") or str(DEFAULT_SEQUENCE))
    except SequenceError:
        return None


def recording_path(config: LaunchConfig, run_dir: Path, nodes: tuple[NodeSpec, ...]) -> Path | None:
    """<run dir>/<run_name>-<UTC now>.mcap for the recorder among `nodes`, None without one;
    LaunchConfigError for a run_name that cannot name a file."""
    recorders = [spec for spec in nodes if spec.executable == "recorder"]
    if not recorders:
        return None
    try:
        return run_file_path(run_dir, config.parameter(recorders[0].name, "run_name") or "run",
                             datetime.now(timezone.utc))
    except ValueError as error:
        raise LaunchConfigError(f"{recorders[0].name}.run_name: {error}") from None


def host_keystore(config: LaunchConfig, host: Host, keys: str | Path | None) -> Path | None:
    """The keystore `keys` of `host` (deploy-ros provision's DIR/<host>/keys), checked to hold the
    private key of every principal of the host; None when the configuration does not authenticate.
    HostError naming what is wrong."""
    if not config.authenticate:
        if keys is not None:
            raise HostError("--keys", "launcher.authenticate is false: the nodes use no keys")
        return None
    if keys is None:
        raise HostError("--keys", f"host {host.name} runs from its own keystore: deploy-ros provision "
                                  f"{config.path} --out DIR writes it to DIR/{host.name}/keys")
    try:
        keystore = Keystore.load(keys)
        for principal in sorted(host_principals(config, host)):
            keystore.private_key(principal)
    except KeyFileError as error:
        raise HostError("--keys", str(error)) from None
    return keystore.directory.resolve()


def prepare_run(config_path: str | Path, run_dir: str | Path | None, host: str | None = None,
                keys: str | Path | None = None) -> PreparedRun:
    """Load the configuration and fill the run directory (a new temporary one for None) for every
    node, or for `host`'s nodes from its keystore `keys`; LaunchConfigError, HostError or
    RunDirectoryError, before anything is started."""
    config = load_launch_config(config_path)
    if host is None:
        if keys is not None:
            raise HostError("--keys", "only with --host: a run of every node makes its own keystore")
        chosen, given_keys = None, None
    else:
        try:
            chosen = config.host(host)
        except LaunchConfigError as error:
            raise HostError("--host", str(error)) from None
        given_keys = host_keystore(config, chosen, keys)
    if run_dir is not None:
        run_dir = Path(run_dir).resolve()
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise RunDirectoryError(f"cannot create {run_dir}: {error.strerror}") from None
        if any(run_dir.iterdir()):
            raise RunDirectoryError(f"{run_dir} is not empty (a run needs a fresh journal)")
    else:
        run_dir = Path(tempfile.mkdtemp(prefix="deploy-ros-run-"))
    keystore = create_run_keystore(config, run_dir) if chosen is None else given_keys
    nodes = config.nodes if chosen is None else chosen.nodes
    recording = recording_path(config, run_dir, nodes)
    parameters = write_run_parameters(config, run_dir, keystore, recording, nodes)
    return PreparedRun(config, run_dir, parameters, keystore, recording, sequencer_sequence(config), chosen)


def _serve(display, supervise, signals, wait, started: str) -> int:
    """Keep the nodes running, wait() between looks at child exits, until a signal (exit 0)."""
    display.line(started)
    while not signals:
        wait()
        supervise()
    display.line("stopping the nodes")
    return 0


def _exit_watch(group: ProcessGroup, display: Display, sequencer_names: set[str], serving: bool,
                deployment_started: list) -> Callable[[], str | None]:
    """What launch() calls while it waits: it shows every child that exited, and returns why the
    run ends when that is the sequencer, or any node before the deployment started (None while
    serving: nodes come and go then)."""
    def supervise() -> str | None:
        for child in group.newly_exited():
            if serving:
                display.line(f"process {child.name} (pid {child.pid}) exited with code {child.poll()}")
                continue
            display.line(f"process {child.name} (pid {child.pid}) exited with code {child.poll()}; "
                         f"last log lines:\n{child.log_tail(8)}")
            if child.name in sequencer_names:
                return f"the sequencer process exited with code {child.poll()}"
            if not deployment_started:
                return f"process {child.name} exited with code {child.poll()} before the deployment started"
        return None
    return supervise


def launch(run: PreparedRun, step_mode: bool, nodes_only: bool, discovery: Discovery = Discovery()) -> int:
    """Start the nodes of `run`, run the deployment (step mode if `step_mode` or the configuration
    says so) or, `nodes_only` or on a host that does not run it, serve until a signal; the exit
    status. `discovery`: how the nodes and the launcher find the others."""
    config, run_dir = run.config, run.run_dir
    os.environ.update(discovery.environment())
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    sequence = run.sequence
    actuator_ids = [] if sequence is None else [a for members in sequence.actuator_sets.values() for a in members]

    display = Display(sys.stdout, sys.stdout.isatty())
    signals = []
    previous = {signum: signal.signal(signum, lambda signum, frame: signals.append(signum))
                for signum in EXIT_SIGNAL}
    group = ProcessGroup(run_dir, env, table_dir=run_dir)
    deployment_started = []
    supervise = _exit_watch(group, display, {spec.name for spec in run.nodes if spec.executable == "sequencer"},
                            nodes_only or not run.runs_deployment, deployment_started)

    where = "" if run.host is None else f" host {run.host.name}"
    print(f"deploy-ros launch: {config.path}{where} -> run directory {run_dir}; ROS_DOMAIN_ID "
          f"{os.environ.get('ROS_DOMAIN_ID', '0')}, discovery {discovery}", flush=True)
    context = session = None
    try:
        for spec in run.nodes:
            command = node_command(spec, [config.structure_file, run.parameters], sys.executable)
            child = group.start(spec.name, command, spec.executable)
            display.line(f"started {spec.name} ({spec.executable}) pid {child.pid}")
        if not run.runs_deployment:
            return _serve(display, supervise, signals, lambda: time.sleep(0.1),
                          f"nodes of host {run.host.name} started; host {config.operator_host.name} runs "
                          f"the deployment; Ctrl-C stops them")
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from deploy_ros.launcher.session import DeploymentSession

        context = rclpy.Context()
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
        keystore = None if run.keystore is None else Keystore.load(run.keystore)
        session = DeploymentSession(context, display, None if sequence is None else sequence.checksum,
                                    keystore=keystore, operator_key=keystore and keystore.private_key(OPERATOR))
        if nodes_only:
            return _serve(display, supervise, signals, lambda: session.client.spin(0.1),
                          "nodes started; run the deployment through /sequencer/run_deployment; Ctrl-C stops them")
        problem = session.wait_ready(actuator_ids, config.startup_timeout_s, supervise, lambda: bool(signals),
                                     [spec.name for spec in config.nodes_of("recorder")])
        if problem:
            outcome = Outcome(False, problem, session.elapsed(), session.sequence_id,
                              step_count=session.progress.step_count)
            display.finish()
        else:
            display.line(f"[{session.elapsed():6.1f} s] every node is up")
            deployment_started.append(True)
            outcome = session.run(step_mode or config.step_mode, config.run_timeout_s, config.hold_timeout_s,
                                  supervise, lambda: bool(signals))
            if not outcome.deployed:  # a second signal cuts the wait short
                session.wait_coil_at_rest(config.rest_timeout_s, lambda: len(signals) > 1)
    finally:
        if session is not None:
            session.close()
        codes = group.stop_all()
        if context is not None:
            context.try_shutdown()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    _print_summary(run, session, outcome, group, codes)
    if signals:
        return EXIT_SIGNAL[signals[0]]
    return EXIT_DEPLOYED if outcome.deployed else EXIT_NOT_DEPLOYED


def _print_summary(run: PreparedRun, session, outcome: Outcome, group: ProcessGroup, codes: dict) -> None:
    """The summary of a deployment run: outcome, messages not shown, the recording, unclean exits."""
    outcome = Outcome(**{**outcome.__dict__, "run_dir": str(run.run_dir)})
    print(summary(outcome, session.progress, session.step_names), flush=True)
    client = session.client
    if client.states_refused:
        print(f"  sequence states refused and not shown: {client.states_refused} (of another sequence, "
              f"out of order, stamped ahead or malformed)", flush=True)
    for topic, count in sorted(client.refused.items()):
        print(f"  {topic}: {count} messages not shown (not signed by their sender, replayed or stale)", flush=True)
    if run.recording is not None:
        print(f"  recording: {run.recording} (deploy-ros report {run.recording})", flush=True)
    unclean = {name: code for name, code in codes.items() if code not in (0, None)}
    if unclean:
        print(f"  processes that did not exit cleanly: {unclean}", flush=True)
        for name in unclean:
            child = group.get(name)
            if not child.reported_exit:  # exits during the run were shown with their log already
                print(f"  last log lines of {name}:\n" + textwrap.indent(child.log_tail(12), "    "), flush=True)
