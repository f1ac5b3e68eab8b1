"""The launch configuration: which node processes to start with which parameter files.

A launch configuration is a ROS 2 parameter file (config/deploy_ros.yaml): one section per node,
plus a `launcher` section for `deploy-ros launch` and launch/deploy.launch.py:

    launcher:
      ros__parameters:
        structure_file: prototype_1p7m.yaml     # structure.* for every node (passed first)
        nodes: [sequencer, "hairpin_set1=hairpin_actuator", ..., lifecycle_manager]   # name or name=executable
        startup_timeout_s: 30.0                  # every node up and reporting
        run_timeout_s: 300.0                     # the whole deployment
        hold_timeout_s: 20.0                     # a HOLD longer than this aborts (0 = wait)
        rest_timeout_s: 5.0                      # after a run that did not deploy, wait this long for
                                                 # the coil to come to rest before stopping the nodes
        step_mode: false
        authenticate: true                       # a fresh keystore per run (key_dir of every node)
        hosts:                                   # unset: every node on one host, SINGLE_HOST
          flight: [sequencer, predictor, monitor, lifecycle_manager]
          actuators: [coil_mechanism, hairpin_set1, hairpin_set2, structure_simulator]
          ground: [launcher, recorder]           # `launcher`: this host runs the deployment

`hosts` places every node of `nodes`, and the `launcher` (the operator: it sends the goal and
holds the operator key), on exactly one named host; `deploy-ros launch --host NAME` starts one
host's nodes, `deploy-ros provision` writes each host the keys of its own principals.

Relative paths (`structure_file`, and every node parameter whose name ends in `_file` or `_dir`)
are relative to the directory of the configuration file. The nodes are managed (lifecycle)
nodes: a `lifecycle_manager` among them brings the others up (its node_names default to every
other node launched, in launch order). Pure: no ROS, no processes.
"""
from __future__ import annotations

import os
import re
import secrets
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from deploy_ros.mock.hairpin import DEFAULT_ACTUATORS
from deploy_ros.model.files import config_path
from deploy_ros.security.keys import (
    COIL_MECHANISM, FIXED_PRINCIPALS, MASTER_KEY_BYTES, MONITOR, OPERATOR, PREDICTOR, SENSOR, SEQUENCER,
    create_keystore)
from deploy_ros.model.validation import is_finite_number
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, SequenceError, load_sequence

DEFAULT_CONFIG = config_path("deploy_ros.yaml")
"""The default launch configuration: the 1.7 m prototype with mock hardware."""

NODE_EXECUTABLES = ("sequencer", "hairpin_actuator", "coil_mechanism", "predictor", "monitor",
                    "structure_simulator", "recorder", "lifecycle_manager")
"""Executables of deploy_ros (setup.py console scripts, modules deploy_ros.nodes.<name>)."""
LIFECYCLE_MANAGER = "lifecycle_manager"
"""The executable that brings the managed nodes up (deploy_ros.nodes.lifecycle_manager)."""

LAUNCHER = "launcher"
PARAMS = "ros__parameters"
NODE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
PATH_SUFFIXES = ("_file", "_dir")

LAUNCHER_DEFAULTS = {
    "structure_file": "prototype_1p7m.yaml",
    "nodes": list(NODE_EXECUTABLES),
    "startup_timeout_s": 30.0,
    "run_timeout_s": 300.0,
    "hold_timeout_s": 20.0,
    "rest_timeout_s": 5.0,
    "step_mode": False,
    "authenticate": True,
    "hosts": None,
}
SINGLE_HOST = "local"
"""The one host of a configuration without launcher.hosts: every node, and the launcher."""


class LaunchConfigError(ValueError):
    """A launch configuration that cannot be used; the message says what and where."""


@dataclass(frozen=True)
class NodeSpec:
    """One process: ROS node name and deploy_ros executable."""

    name: str
    executable: str


@dataclass(frozen=True)
class Host:
    """One machine of a deployment: the node processes it runs, in launch order, and whether it
    runs the deployment (`launcher` in its launcher.hosts entry: it sends the goal as operator)."""

    name: str
    nodes: tuple[NodeSpec, ...]
    operator: bool


@dataclass(frozen=True)
class LaunchConfig:
    path: Path
    structure_file: Path
    nodes: tuple[NodeSpec, ...]
    parameters: dict  # node name -> its ros__parameters, paths resolved
    startup_timeout_s: float
    run_timeout_s: float
    hold_timeout_s: float
    rest_timeout_s: float
    step_mode: bool
    authenticate: bool
    hosts: tuple[Host, ...]
    extra_sections: dict = field(default_factory=dict)  # sections of nodes not launched (kept)

    def node(self, name: str) -> NodeSpec | None:
        return next((spec for spec in self.nodes if spec.name == name), None)

    def host(self, name: str) -> Host:
        """The host called `name`; LaunchConfigError naming the hosts there are."""
        found = next((host for host in self.hosts if host.name == name), None)
        if found is None:
            raise LaunchConfigError(f"no host {name!r} in {self.path} (hosts: {', '.join(h.name for h in self.hosts)})")
        return found

    @property
    def operator_host(self) -> Host:
        return next(host for host in self.hosts if host.operator)

    def nodes_of(self, executable: str) -> list[NodeSpec]:
        return [spec for spec in self.nodes if spec.executable == executable]

    def parameter(self, node: str, name: str, default=None):
        return self.parameters.get(node, {}).get(name, default)


def parse_node_entry(entry: object) -> NodeSpec:
    """'name' (executable of the same name) or 'name=executable'."""
    if not isinstance(entry, str):
        raise LaunchConfigError(f"launcher.nodes: entry {entry!r} is not a string")
    name, _, executable = entry.partition("=")
    name, executable = name.strip(), (executable.strip() or name.strip())
    if not NODE_NAME.match(name):
        raise LaunchConfigError(f"launcher.nodes: {name!r} is not a valid ROS node name")
    if executable not in NODE_EXECUTABLES:
        raise LaunchConfigError(f"launcher.nodes: {entry!r}: unknown executable {executable!r} "
                                f"(one of {', '.join(NODE_EXECUTABLES)})")
    return NodeSpec(name, executable)


def _resolve(value, base: Path):
    if isinstance(value, str) and value and not Path(value).is_absolute():
        return str((base / value).resolve())
    return value


def resolve_paths(parameters: dict, base: Path) -> dict:
    """A copy of a node's ros__parameters with relative *_file / *_dir strings made absolute."""
    out = {}
    for key, value in parameters.items():
        if isinstance(value, dict):
            out[key] = resolve_paths(value, base)
        elif key.endswith(PATH_SUFFIXES):
            out[key] = _resolve(value, base)
        else:
            out[key] = value
    return out


def _number(settings: dict, name: str, minimum: float = 0.0) -> float:
    value = settings[name]
    if not is_finite_number(value) or value < minimum:
        raise LaunchConfigError(f"launcher.{name} = {value!r} must be a finite number >= {minimum:g}")
    return float(value)


def load_launch_config(path: str | Path) -> LaunchConfig:
    """Read and check a launch configuration; LaunchConfigError naming the problem."""
    path = Path(path).resolve()
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise LaunchConfigError(f"cannot read {path}: {error.strerror or error}") from None
    except yaml.YAMLError as error:
        raise LaunchConfigError(f"{path} is not valid YAML: {error}") from None
    if not isinstance(document, dict):
        raise LaunchConfigError(f"{path}: a ROS parameter file is a mapping of node name to section")
    base = path.parent
    sections = {}
    for name, section in document.items():
        if not isinstance(section, dict) or not isinstance(section.get(PARAMS, {}), dict):
            raise LaunchConfigError(f"{path}: section {name!r} must be a mapping with {PARAMS}")
        sections[str(name)] = dict(section.get(PARAMS) or {})
    settings = {**LAUNCHER_DEFAULTS, **sections.pop(LAUNCHER, {})}
    unknown = sorted(set(settings) - set(LAUNCHER_DEFAULTS))
    if unknown:
        raise LaunchConfigError(f"{path}: unknown launcher settings {unknown} (known: {sorted(LAUNCHER_DEFAULTS)})")
    if not isinstance(settings["nodes"], list) or not settings["nodes"]:
        raise LaunchConfigError("launcher.nodes must be a non-empty list")
    nodes = tuple(parse_node_entry(entry) for entry in settings["nodes"])
    names = [spec.name for spec in nodes]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise LaunchConfigError(f"launcher.nodes: node names used twice: {twice}")
    if "sequencer" not in [spec.executable for spec in nodes]:
        raise LaunchConfigError("launcher.nodes: a deployment needs a sequencer")
    if LIFECYCLE_MANAGER not in [spec.executable for spec in nodes]:
        raise LaunchConfigError(f"launcher.nodes: no {LIFECYCLE_MANAGER}: the managed nodes would stay unconfigured")
    for flag in ("step_mode", "authenticate"):
        if not isinstance(settings[flag], bool):
            raise LaunchConfigError(f"launcher.{flag} = {settings[flag]!r} must be true or false")
    structure = Path(_resolve(str(settings["structure_file"]), base))
    if not structure.is_file():
        raise LaunchConfigError(f"launcher.structure_file: {structure} does not exist")
    parameters = {name: resolve_paths(params, base) for name, params in sections.items()}
    _check_hosting(nodes, parameters)
    hosts = parse_hosts(settings["hosts"], nodes)
    return LaunchConfig(
        path=path, structure_file=structure, nodes=nodes,
        parameters={spec.name: parameters.get(spec.name, {}) for spec in nodes},
        startup_timeout_s=_number(settings, "startup_timeout_s", 1.0),
        run_timeout_s=_number(settings, "run_timeout_s", 1.0),
        hold_timeout_s=_number(settings, "hold_timeout_s"),
        rest_timeout_s=_number(settings, "rest_timeout_s"),
        step_mode=settings["step_mode"], authenticate=settings["authenticate"], hosts=hosts,
        extra_sections={name: p for name, p in parameters.items() if name not in names})


def parse_hosts(hosts, nodes: tuple[NodeSpec, ...]) -> tuple[Host, ...]:
    """launcher.hosts (host name: its node names, `launcher` on the host that runs the deployment)
    as Hosts; None: one host, SINGLE_HOST, with everything. Every node and the launcher on exactly
    one host, else LaunchConfigError."""
    if hosts is None:
        return (Host(SINGLE_HOST, nodes, True),)
    if not isinstance(hosts, dict) or not hosts:
        raise LaunchConfigError("launcher.hosts must map each host name to the list of its nodes")
    names = {spec.name for spec in nodes}
    placed: dict[str, str] = {}
    out = []
    for host, entries in hosts.items():
        if not isinstance(host, str) or not NODE_NAME.match(host):
            raise LaunchConfigError(f"launcher.hosts: host name {host!r} must be a letter, then letters, digits or _")
        if not isinstance(entries, list) or not entries:
            raise LaunchConfigError(f"launcher.hosts.{host} must be a non-empty list of node names")
        for entry in entries:
            if entry != LAUNCHER and entry not in names:
                raise LaunchConfigError(f"launcher.hosts.{host}: {entry!r} is not a node of launcher.nodes "
                                        f"(nor {LAUNCHER}, which marks the host that runs the deployment)")
            if entry in placed:
                raise LaunchConfigError(f"launcher.hosts: {entry} is on two hosts ({placed[entry]} and {host})")
            placed[entry] = host
        out.append(Host(host, tuple(spec for spec in nodes if spec.name in entries), LAUNCHER in entries))
    unplaced = [spec.name for spec in nodes if spec.name not in placed] + [LAUNCHER] * (LAUNCHER not in placed)
    if unplaced:
        raise LaunchConfigError(f"launcher.hosts: on no host: {', '.join(unplaced)} (every node, and the "
                                f"{LAUNCHER}, runs on exactly one)")
    return tuple(out)


def _check_hosting(nodes, parameters: dict) -> None:
    """Every actuator of the sequencer's sequence hosted by exactly one hairpin_actuator node, as
    the nodes' actuator_ids (or their default) say: a section left out hosts every default id,
    so two nodes would answer for one hairpin. A sequence that cannot be read is the sequencer's
    to report."""
    served = _actuator_nodes(nodes, parameters)
    twice = {actuator: names for actuator, names in served.items() if len(names) > 1}
    if twice:
        raise LaunchConfigError("actuators hosted by more than one node: " + "; ".join(
            f"{actuator} ({', '.join(names)})" for actuator, names in sorted(twice.items())))
    missing = [a for a in _sequence_actuators(nodes, parameters) if a not in served]
    if served and missing:  # no hairpin node at all: the actuators are flight software's
        raise LaunchConfigError(f"actuators of the sequence hosted by no node: {', '.join(missing)}")


def _actuator_nodes(nodes, parameters: dict) -> dict[str, list[str]]:
    """Actuator id: the hairpin_actuator nodes hosting it (actuator_ids, or their default)."""
    served: dict[str, list[str]] = {}
    for spec in nodes:
        if spec.executable == "hairpin_actuator":
            for actuator in _actuator_ids(spec, parameters):
                served.setdefault(actuator, []).append(spec.name)
    return served


def _actuator_ids(spec: NodeSpec, parameters: dict) -> list[str]:
    """The actuator ids a hairpin_actuator node hosts (its actuator_ids, or their default)."""
    return [str(actuator) for actuator in parameters.get(spec.name, {}).get("actuator_ids", DEFAULT_ACTUATORS)]


def _sequence_actuators(nodes, parameters: dict) -> list[str]:
    """The actuator ids of the sequencer's sequence; none if it cannot be read (the sequencer
    reports that)."""
    sequencer = next(spec.name for spec in nodes if spec.executable == "sequencer")
    try:
        sequence = load_sequence(parameters.get(sequencer, {}).get("sequence_file", str(DEFAULT_SEQUENCE)))
    except SequenceError:
        return []
    return [a for members in sequence.actuator_sets.values() for a in members]


RUN_KEYSTORE = "keys"
"""The run directory's keystore (deploy_ros.security.keys), when the run authenticates."""

SIGNING_PRINCIPALS = {"sequencer": SEQUENCER, "coil_mechanism": COIL_MECHANISM, "predictor": PREDICTOR,
                      "monitor": MONITOR, "structure_simulator": SENSOR}
"""The principal each node of these executables signs as; a hairpin_actuator signs as each
actuator it hosts, and the launcher as the operator."""
KEYED_EXECUTABLES = (*SIGNING_PRINCIPALS, "hairpin_actuator")
"""The nodes that sign or check messages, given the run's keystore as key_dir."""


def run_principals(config: LaunchConfig) -> set[str]:
    """Every principal of a run: the fixed ones and every actuator hosted or sequenced."""
    return (set(FIXED_PRINCIPALS) | set(_actuator_nodes(config.nodes, config.parameters))
            | set(_sequence_actuators(config.nodes, config.parameters)))


def host_principals(config: LaunchConfig, host: Host) -> set[str]:
    """The principals whose private keys `host` needs: those its nodes sign as, and the operator
    on the host that runs the deployment."""
    out = {OPERATOR} if host.operator else set()
    for spec in host.nodes:
        if spec.executable in SIGNING_PRINCIPALS:
            out.add(SIGNING_PRINCIPALS[spec.executable])
        elif spec.executable == "hairpin_actuator":
            out.update(_actuator_ids(spec, config.parameters))
    return out


def create_run_keystore(config: LaunchConfig, run_dir: Path) -> Path | None:
    """The run's keystore <run dir>/RUN_KEYSTORE, derived from a fresh master key that is then forgotten,
    with a principal for every actuator hosted or sequenced; None when authenticate is off."""
    if not config.authenticate:
        return None
    return create_keystore(Path(run_dir) / RUN_KEYSTORE, run_principals(config))


def provision(config: LaunchConfig, out_dir: Path) -> dict[str, Path]:
    """<out_dir>/<host>/RUN_KEYSTORE for every host, from one fresh master key that is then
    forgotten: each with every principal's public key and the private keys of host_principals
    only. Before anything is written: LaunchConfigError when authenticate is off, FileExistsError
    when a host's keystore exists."""
    if not config.authenticate:
        raise LaunchConfigError("launcher.authenticate is false: the deployment uses no keys")
    stores = {host.name: Path(out_dir) / host.name / RUN_KEYSTORE for host in config.hosts}
    existing = [str(path) for path in stores.values() if os.path.lexists(path)]
    if existing:
        raise FileExistsError(f"{', '.join(existing)} exists: keys are provisioned into new directories only")
    master = secrets.token_bytes(MASTER_KEY_BYTES)
    principals = run_principals(config)
    for host in config.hosts:
        stores[host.name].parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        create_keystore(stores[host.name], principals, master, private=host_principals(config, host))
    return stores


def run_parameters(config: LaunchConfig, run_dir: Path, keystore: Path | None, recording: Path | None = None,
                   nodes: tuple[NodeSpec, ...] | None = None) -> dict:
    """The parameter file content of one run: the section of each node of `nodes` (None: every
    node launched; one host's), with the run's
    journal directory for sequencers, its state directory for actuators and coil mechanisms
    (their state survives a restart of their process), the run's keystore for every node of
    KEYED_EXECUTABLES, for
    recorders the files to embed (this configuration, its structure file, the sequencer's
    sequence file) and the MCAP path `recording` (None: the recorder names it), and for lifecycle
    managers without node_names every other node launched, on every host, in launch order."""
    document = {}
    managed = [spec.name for spec in config.nodes if spec.executable != LIFECYCLE_MANAGER]
    for spec in config.nodes if nodes is None else nodes:
        params = dict(config.parameters.get(spec.name, {}))
        if spec.executable == LIFECYCLE_MANAGER and not params.get("node_names"):
            params["node_names"] = managed
        if spec.executable == "sequencer" and not params.get("journal_dir"):
            params["journal_dir"] = str(run_dir / "journal")
        if spec.executable in ("hairpin_actuator", "coil_mechanism") and not params.get("state_dir"):
            params["state_dir"] = str(run_dir / "state")
        if spec.executable == "recorder":
            sequencer = config.nodes_of("sequencer")[0].name
            for name, value in (("config_file", config.path), ("structure_file", config.structure_file),
                                ("sequence_file", config.parameter(sequencer, "sequence_file")),
                                ("output_path", recording)):
                if value and not params.get(name):
                    params[name] = str(value)
        if keystore is not None and spec.executable in KEYED_EXECUTABLES:
            params["key_dir"] = str(keystore)
        document[spec.name] = {PARAMS: params}
    return document


def write_run_parameters(config: LaunchConfig, run_dir: Path, keystore: Path | None,
                         recording: Path | None = None, nodes: tuple[NodeSpec, ...] | None = None) -> Path:
    """Write run_parameters() to run_dir/parameters.yaml and return its path."""
    path = Path(run_dir) / "parameters.yaml"
    text = ("# Written by deploy-ros launch from " + str(config.path) + " (paths resolved).\n"
            + yaml.safe_dump(run_parameters(config, Path(run_dir), keystore, recording, nodes), sort_keys=False))
    path.write_text(text, encoding="utf-8")
    return path


def node_arguments(spec: NodeSpec, parameter_files) -> list[str]:
    """ROS arguments of one node process: its name, then the parameter files in order."""
    args = ["--ros-args", "-r", f"__node:={spec.name}"]
    for path in parameter_files:
        args += ["--params-file", str(path)]
    return args


def node_command(spec: NodeSpec, parameter_files, python: str) -> list[str]:
    """The command line of one node process (the module of its executable under `python`)."""
    return [python, "-m", f"deploy_ros.nodes.{spec.executable}", *node_arguments(spec, parameter_files)]
