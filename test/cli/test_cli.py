"""The `deploy-ros` dispatcher: subcommands, help, and the bad-input convention (exit 2)."""

import argparse
import importlib
import json
import pathlib
import subprocess
import sys

import pytest

from deploy_ros.cli import main as cli
from deploy_ros.model import topics

DEPLOY_ROS = pathlib.Path(sys.executable).parent / "deploy-ros"


def test_every_listed_subcommand_registers():
    parser = cli.build_parser()
    (subparsers,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for name in cli.SUBCOMMANDS:
        module = importlib.import_module(f"deploy_ros.cli.{name}")
        assert callable(module.register), name
        command = name.replace("_", "-")  # module evaluate_monitor: subcommand evaluate-monitor
        assert command in subparsers.choices, f"deploy_ros.cli.{name}.register added no {command!r}"
        assert callable(subparsers.choices[command].get_default("func")), name


def test_console_script_help():
    result = subprocess.run([str(DEPLOY_ROS), "--help"], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    for name in cli.SUBCOMMANDS:
        assert name.replace("_", "-") in result.stdout


def test_missing_subcommand_exits_2(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main([])
    assert exit_info.value.code == 2
    assert "SUBCOMMAND" in capsys.readouterr().err


def test_bad_option_value_names_the_option(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["interfaces", "--kind", "bogus"])
    assert exit_info.value.code == 2
    assert "--kind" in capsys.readouterr().err


def test_input_error_names_the_parameter_and_exits_2(capsys):
    assert cli.main(["interfaces", "--name", "/no/such/topic"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("deploy-ros interfaces: error: --name: ")
    assert "/no/such/topic" in captured.err


def test_interfaces_json_lists_the_whole_topic_table(capsys):
    assert cli.main(["interfaces", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [t["name"] for t in data["topics"]] == [t.name for t in topics.TOPICS]
    assert [s["name"] for s in data["services"]] == [s.name for s in topics.SERVICES]
    assert [a["name"] for a in data["actions"]] == [a.name for a in topics.ACTIONS]


def test_interfaces_table_one_topic(capsys):
    assert cli.main(["interfaces", "--name", topics.SEQUENCE_STATE.name]) == 0
    out = capsys.readouterr().out
    assert "reliable/transient_local/1" in out and topics.SEQUENCE_STATE.type in out


def test_soak_refuses_a_directory_that_already_holds_a_soak_and_touches_nothing(tmp_path, capsys):
    (tmp_path / "run-0000").mkdir()
    assert cli.main(["soak", "--runs", "1", "--out", str(tmp_path)]) == 2
    assert "--out" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run-0000"]


def test_soak_refuses_a_domain_where_nodes_already_run_and_touches_nothing(tmp_path, ros_node, ros_domain_id, capsys):
    out = tmp_path / "soak"
    assert cli.main(["soak", "--runs", "1", "--domain", str(ros_domain_id), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--domain" in err and ros_node.node.get_name() in err
    assert not out.exists()


def test_evaluate_monitor_refuses_bad_arguments(capsys):
    assert cli.main(["evaluate-monitor", "--runs", "0"]) == 2
    assert "--runs" in capsys.readouterr().err
    assert cli.main(["evaluate-monitor", "--workers", "0"]) == 2


def test_a_structure_that_cannot_lie_flat_is_refused_by_every_command(capsys):
    contiguous = "test/data/contiguous_1p7m.yaml"
    for command in (["plan", contiguous], ["figures", "/tmp/unused-figures", "--structure", contiguous]):
        assert cli.main(command) == 2
        assert "squares 1 and 2 overlap by 28.7 mm when flat" in capsys.readouterr().err
