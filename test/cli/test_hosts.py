"""Hosts in the launch configuration without a network: which host runs which node, the keys
`deploy-ros provision` gives each host, what `deploy-ros launch --host` prepares and refuses; and,
over DDS on loopback, a node started from a keystore without its own key refusing to configure,
its reason in the lifecycle manager's. test_system_hosts.py runs the hosts in network namespaces."""
import re
import stat
import sys

import pytest
import yaml

from lifecycle_harness import transition
from system_harness import CONFIG, STRUCTURE, THREE_HOSTS, write_config

from deploy_ros.cli.main import main
from deploy_ros.launcher.config import (
    SINGLE_HOST, LaunchConfigError, host_principals, load_launch_config, provision, run_principals)
from deploy_ros.launcher.deployment import HostError, prepare_run
from deploy_ros.nodes.lifecycle_manager import manager_command
from deploy_ros.security.keys import PUBLIC_KEYS_FILE, KeyFileError, Keystore

NODES = ["recorder", "sequencer", "coil_mechanism", "hairpin_set1=hairpin_actuator", "hairpin_set2=hairpin_actuator",
         "predictor", "structure_simulator", "monitor", "lifecycle_manager"]
SET1 = [f"set1_arm{a}" for a in range(4)]
SET2 = [f"set2_arm{a}" for a in range(4)]
ACTUATOR_SECTIONS = {"hairpin_set1": {"actuator_ids": SET1}, "hairpin_set2": {"actuator_ids": SET2}}


def three_hosts(tmp_path, **launcher):
    return write_config(tmp_path, {"nodes": NODES, "hosts": THREE_HOSTS, **launcher}, ACTUATOR_SECTIONS)


def test_without_hosts_every_node_and_the_launcher_are_on_one_host():
    config = load_launch_config(CONFIG)
    (host,) = config.hosts
    assert host.name == SINGLE_HOST and host.nodes == config.nodes and host.operator
    assert host_principals(config, host) == run_principals(config)


def test_each_host_runs_its_nodes_in_launch_order_and_one_runs_the_deployment(tmp_path):
    config = load_launch_config(three_hosts(tmp_path))
    assert sorted(host.name for host in config.hosts) == ["actuators", "flight", "ground"]
    assert [spec.name for spec in config.host("actuators").nodes] == ["coil_mechanism", "hairpin_set1",
                                                                      "hairpin_set2", "structure_simulator"]
    assert config.operator_host.name == "ground" and not config.host("flight").operator
    assert host_principals(config, config.host("flight")) == {"sequencer", "predictor", "monitor"}
    assert host_principals(config, config.host("actuators")) == {"coil_mechanism", "sensor", *SET1, *SET2}
    assert host_principals(config, config.host("ground")) == {"operator"}
    with pytest.raises(LaunchConfigError, match="no host 'moon' in .* \\(hosts: actuators, flight, ground\\)"):
        config.host("moon")


@pytest.mark.parametrize("hosts, message", [
    ({**THREE_HOSTS, "ground": ["recorder"]}, "on no host: launcher \\(every node, and the launcher, runs on exactly one\\)"),
    ({**THREE_HOSTS, "flight": THREE_HOSTS["flight"][:-1]}, "on no host: lifecycle_manager"),
    ({**THREE_HOSTS, "spare": ["monitor"]}, "monitor is on two hosts \\(flight and spare\\)"),
    ({**THREE_HOSTS, "ground": ["launcher", "recorder", "talker"]}, "'talker' is not a node of launcher.nodes"),
    ({**THREE_HOSTS, "ground": []}, "launcher.hosts.ground must be a non-empty list"),
    ({**THREE_HOSTS, "9th": ["launcher"], "ground": ["recorder"]}, "host name '9th' must be a letter"),
    (["flight"], "must map each host name to the list of its nodes"),
])
def test_hosts_that_leave_a_node_out_place_it_twice_or_name_no_node_are_refused(tmp_path, hosts, message):
    with pytest.raises(LaunchConfigError, match=message):
        load_launch_config(write_config(tmp_path, {"nodes": NODES, "hosts": hosts}, ACTUATOR_SECTIONS))


def test_provision_gives_each_host_every_public_key_and_only_its_own_private_keys(tmp_path, capsys):
    path = three_hosts(tmp_path)
    assert main(["provision", str(path), "--out", str(tmp_path / "keys")]) == 0
    config = load_launch_config(path)
    listings = set()
    for host in config.hosts:
        directory = tmp_path / "keys" / host.name / "keys"
        keystore = Keystore.load(directory)
        assert keystore.principals == run_principals(config)
        private = {file.stem for file in directory.glob("*.key")}
        assert private == host_principals(config, host)
        for principal in private:  # each matches its public key, readable by its owner only
            keystore.private_key(principal)
            assert stat.S_IMODE((directory / f"{principal}.key").stat().st_mode) == 0o600
        for principal in run_principals(config) - private:
            with pytest.raises(KeyFileError, match=f"holds no private key of '{principal}'"):
                keystore.private_key(principal)
        listings.add((directory / PUBLIC_KEYS_FILE).read_text())
    assert len(listings) == 1  # one master key: every host checks the others' signatures
    assert "ground/keys: private keys of operator; public keys of all 14 principals" in capsys.readouterr().out
    # again into the same directory: refused, and nothing changed
    before = {p: p.read_bytes() for p in (tmp_path / "keys").rglob("*") if p.is_file()}
    assert main(["provision", str(path), "--out", str(tmp_path / "keys")]) == 2
    assert "--out: " in capsys.readouterr().err
    assert {p: p.read_bytes() for p in (tmp_path / "keys").rglob("*") if p.is_file()} == before


def test_provision_names_principals_no_host_signs_as_and_refuses_a_run_without_keys(tmp_path, capsys):
    nodes = ["sequencer", "monitor", "predictor", "lifecycle_manager"]  # actuators and sensor: flight software's
    path = write_config(tmp_path, {"nodes": nodes, "hosts": {"flight": [*nodes, "launcher"]}})
    stores = provision(load_launch_config(path), tmp_path / "keys")
    assert sorted(stores) == ["flight"]
    assert main(["provision", str(path), "--out", str(tmp_path / "more")]) == 0
    assert "no host holds the private keys of coil_mechanism, sensor, set1_arm0" in capsys.readouterr().out
    (tmp_path / "off").mkdir()
    off = write_config(tmp_path / "off", {"authenticate": False})
    with pytest.raises(LaunchConfigError, match="authenticate is false"):
        provision(load_launch_config(off), tmp_path / "none")


def test_a_host_run_starts_its_nodes_from_its_keystore_and_gives_the_manager_every_node(tmp_path):
    path = three_hosts(tmp_path)
    provision(load_launch_config(path), tmp_path / "keys")
    flight = prepare_run(path, tmp_path / "flight", "flight", tmp_path / "keys" / "flight" / "keys")
    assert [spec.name for spec in flight.nodes] == THREE_HOSTS["flight"] and not flight.runs_deployment
    assert flight.recording is None and not (tmp_path / "flight" / "keys").exists()
    document = yaml.safe_load(flight.parameters.read_text())
    assert list(document) == THREE_HOSTS["flight"]
    assert document["lifecycle_manager"]["ros__parameters"]["node_names"] == [
        "recorder", "sequencer", "coil_mechanism", "hairpin_set1", "hairpin_set2", "predictor",
        "structure_simulator", "monitor"]  # remote ones too: the manager's ACTIVE is every node's
    assert document["sequencer"]["ros__parameters"]["key_dir"] == str(tmp_path / "keys" / "flight" / "keys")
    ground = prepare_run(path, tmp_path / "ground", "ground", tmp_path / "keys" / "ground" / "keys")
    assert ground.runs_deployment and ground.recording.parent == tmp_path / "ground"
    assert list(yaml.safe_load(ground.parameters.read_text())) == ["recorder"]


@pytest.mark.parametrize("host, keys, option, message", [
    ("moon", "flight", "--host", "no host 'moon'"),
    ("flight", None, "--keys", "host flight runs from its own keystore: deploy-ros provision .* writes it to "
                               "DIR/flight/keys"),
    ("flight", "actuators", "--keys", "holds no private key of 'monitor'"),
    ("ground", "flight", "--keys", "holds no private key of 'operator'"),
    (None, "flight", "--keys", "only with --host"),
])
def test_a_host_run_with_another_hosts_keys_or_an_unknown_host_is_refused_before_anything_is_made(
        tmp_path, host, keys, option, message):
    path = three_hosts(tmp_path)
    provision(load_launch_config(path), tmp_path / "keys")
    with pytest.raises(HostError, match=message) as refused:
        prepare_run(path, tmp_path / "run", host, None if keys is None else tmp_path / "keys" / keys / "keys")
    assert refused.value.option == option and not (tmp_path / "run").exists()


@pytest.mark.parametrize("arguments, message", [
    (["--static-peers", "10.0.0.2"], "--static-peers: only with --host"),
    (["--discovery-range", "SUBNET"], "--discovery-range: only with --host"),
    (["--host", "flight", "--discovery-range", "everywhere"], "--discovery-range: 'everywhere' is not one of"),
    (["--host", "flight", "--static-peers", "10.0.0.2,,10.0.0.3"], "--static-peers: .* is not a comma-separated"),
])
def test_discovery_beyond_loopback_is_only_for_a_host_run(tmp_path, capsys, arguments, message):
    assert main(["launch", str(three_hosts(tmp_path)), "--run-dir", str(tmp_path / "run"), *arguments]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "run").exists()


def test_a_node_whose_keystore_lacks_its_own_key_refuses_to_configure_and_says_so(tmp_path, spawn, ros_node):
    """The flight host's keystore given to the coil mechanism (an actuators node): configure fails,
    and the lifecycle manager stays out of ACTIVE quoting the node's reason."""
    path = three_hosts(tmp_path)
    provision(load_launch_config(path), tmp_path / "keys")
    flight_keys = tmp_path / "keys" / "flight" / "keys"
    coil = spawn([sys.executable, "-m", "deploy_ros.nodes.coil_mechanism", "--ros-args", "--params-file",
                  str(STRUCTURE), "-p", f"key_dir:={flight_keys}"], name="coil_mechanism")
    assert not transition(ros_node, "coil_mechanism", "configure")
    reason = f"configure failed: parameter key_dir: keystore {flight_keys} holds no private key of 'coil_mechanism'"
    coil.wait_for_output(reason, 10)
    manager = spawn(manager_command(sys.executable, "coil_mechanism", retry_period_s=1.0), name="lifecycle_manager")
    manager.wait_for_output(f"not active: coil_mechanism: {reason}", 30)
