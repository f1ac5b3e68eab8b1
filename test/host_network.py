"""Several hosts on one machine, for the tests that run a deployment across hosts: one network
namespace per host, each joined by a veth pair to a bridge that sits in a namespace of its own.

    with host_network(["flight", "actuators", "ground"]) as network:
        launcher = network.start("flight", [deploy_ros, "launch", ...], env, log_dir)
        network.cut("actuators")       # its bridge port down: a partition
        network.restore("actuators")

Each host's namespace has its loopback, one veth with an address on SUBNET and a multicast route
on it (DDS discovery under ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET; ROS_STATIC_PEERS works with the
`addresses`), and nothing else: no default route and no link to the machine's own network, so the
DDS traffic of these hosts goes only between them. Namespace and interface names are global to
the machine: every one starts with NAME_PREFIX and a token of its own harness, interfaces stay
within 15 characters, and `close()` (always run by host_network) stops the processes started on
the hosts and deletes every namespace, which takes its interfaces with it.

Needs root and iproute2's `ip`. Where the machine lacks either, or refuses to create a namespace,
the test fails naming what is missing; SKIP_VARIABLE=1 turns that into a skip with the same
reason (never a pass). All namespaces share the machine's one clock: a clock offset between
hosts is the nodes' test_clock_offset_s parameter (deploy_ros.nodes.common.NodeClock).
"""
from __future__ import annotations

import itertools
import os
import re
import shutil
import signal
import subprocess
from contextlib import contextmanager
from pathlib import Path

import pytest

from conftest import Child

NAME_PREFIX = os.environ.get("DEPLOY_ROS_TEST_NETNS_PREFIX", "h25")
"""Namespace and interface names are global: runs side by side (one per work tree) set
DEPLOY_ROS_TEST_NETNS_PREFIX to keep to names of their own."""
if not re.fullmatch(r"[a-z][a-z0-9]{0,4}", NAME_PREFIX):
    raise ValueError(f"DEPLOY_ROS_TEST_NETNS_PREFIX={NAME_PREFIX!r}: 1-5 lower-case letters and digits, "
                     "a letter first (interface names stay within 15 characters)")
SKIP_VARIABLE = "DEPLOY_ROS_TEST_SKIP_NETNS"
"""Set to 1 on a machine without network namespaces (not root, no iproute2): the multi-host tests
are then skipped, with the reason, instead of failing."""
SUBNET = "10.250.25"
"""The hosts' /24: host i (from 0) is SUBNET.(i + 1)."""
IP_TIMEOUT_S = 10.0
_tokens = itertools.count()


class NetworkUnavailable(RuntimeError):
    """The machine cannot make the hosts' network; the message names what is missing."""


def _ip(*args: str) -> None:
    """Run `ip ARGS`; NetworkUnavailable with its error output when it fails."""
    result = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=IP_TIMEOUT_S)
    if result.returncode != 0:
        raise NetworkUnavailable(f"`ip {' '.join(args)}` failed: {result.stderr.strip()}")


def missing_capability() -> str | None:
    """What this machine lacks for network namespaces, or None."""
    missing = []
    if os.geteuid() != 0:
        missing.append("root (ip netns needs CAP_SYS_ADMIN and CAP_NET_ADMIN)")
    if shutil.which("ip") is None:
        missing.append("the `ip` command (iproute2)")
    return " and ".join(missing) or None


def unavailable(reason: str):
    """Fail the test naming `reason`, or skip it when SKIP_VARIABLE=1."""
    message = f"the multi-host test needs network namespaces: {reason}"
    if os.environ.get(SKIP_VARIABLE) == "1":
        pytest.skip(f"{message} ({SKIP_VARIABLE}=1)")
    pytest.fail(f"{message}; set {SKIP_VARIABLE}=1 to skip the multi-host tests on such a machine", pytrace=False)


class HostNetwork:
    """The namespaces of `hosts` and the bridge between them (see the module docstring)."""

    def __init__(self, hosts):
        self.hosts = tuple(hosts)
        token = f"{(os.getpid() * 8 + next(_tokens)) % 0x10000:04x}"
        self.namespaces = {host: f"{NAME_PREFIX}{token}{host}" for host in self.hosts}
        self.switch = f"{NAME_PREFIX}{token}sw"
        self.addresses = {host: f"{SUBNET}.{i + 1}" for i, host in enumerate(self.hosts)}
        self._bridge = f"{NAME_PREFIX}{token}br"
        self._ports = {host: f"{NAME_PREFIX}{token}p{i}" for i, host in enumerate(self.hosts)}
        self._veths = {host: f"{NAME_PREFIX}{token}v{i}" for i, host in enumerate(self.hosts)}
        self._made: list[str] = []  # namespaces created, deleted by close()
        self.children: list[Child] = []

    def open(self) -> None:
        """Create the namespaces, the bridge and every host's link; NetworkUnavailable if the machine refuses."""
        for namespace in (self.switch, *self.namespaces.values()):
            _ip("netns", "add", namespace)
            self._made.append(namespace)
            _ip("-n", namespace, "link", "set", "lo", "up")
        _ip("-n", self.switch, "link", "add", self._bridge, "type", "bridge")
        _ip("-n", self.switch, "link", "set", self._bridge, "up")
        for host, namespace in self.namespaces.items():
            veth, port = self._veths[host], self._ports[host]
            # made in this namespace and moved out at once, so that no end stays in the machine's own
            _ip("-n", namespace, "link", "add", veth, "type", "veth", "peer", "name", port, "netns", self.switch)
            _ip("-n", self.switch, "link", "set", port, "master", self._bridge)
            _ip("-n", self.switch, "link", "set", port, "up")
            _ip("-n", namespace, "addr", "add", f"{self.addresses[host]}/24", "dev", veth)
            _ip("-n", namespace, "link", "set", veth, "up")
            _ip("-n", namespace, "route", "add", "224.0.0.0/4", "dev", veth)

    def close(self) -> None:
        """Stop every process started on the hosts (SIGINT first: a launcher stops its nodes), then
        delete every namespace made (their interfaces go with them)."""
        for child in self.children:
            if child.poll() is None:
                child.signal_group(signal.SIGINT)
        for child in reversed(self.children):
            try:
                child.wait(15.0)
            except subprocess.TimeoutExpired:
                pass
            child.stop()
        for namespace in reversed(self._made):
            subprocess.run(["ip", "netns", "del", namespace], capture_output=True, timeout=IP_TIMEOUT_S)
        self._made = []

    def command(self, host: str, argv) -> list[str]:
        """`argv` run on `host` (in its namespace)."""
        return ["ip", "netns", "exec", self.namespaces[host], *map(str, argv)]

    def start(self, host: str, argv, env: dict, log_dir: Path, name: str | None = None) -> Child:
        """Start `argv` on `host` with `env` (its own process group, logged to log_dir/<host>-<name>.log,
        killed if the test process dies); stopped by close()."""
        name = name or Path(str(argv[0])).name
        child = Child.start(f"{host} {name}", self.command(host, argv), env, Path(log_dir) / f"{host}-{name}.log")
        self.children.append(child)
        return child

    def peers(self, host: str) -> list[str]:
        """The addresses of every other host (ROS_STATIC_PEERS of `host`)."""
        return [address for other, address in self.addresses.items() if other != host]

    def cut(self, host: str) -> None:
        """Take `host`'s bridge port down: it can reach no other host, nor they it."""
        _ip("-n", self.switch, "link", "set", self._ports[host], "down")

    def restore(self, host: str) -> None:
        """Bring `host`'s bridge port up again."""
        _ip("-n", self.switch, "link", "set", self._ports[host], "up")


@contextmanager
def host_network(hosts):
    """A HostNetwork of `hosts`, open, closed on exit; fails (or skips, SKIP_VARIABLE) the test
    naming what the machine lacks."""
    reason = missing_capability()
    if reason:
        unavailable(reason)
    network = HostNetwork(hosts)
    try:
        try:
            network.open()
        except NetworkUnavailable as error:
            unavailable(str(error))
        yield network
    finally:
        network.close()
