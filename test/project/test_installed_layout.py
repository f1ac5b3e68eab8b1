"""deploy_ros installed as colcon's ament_python build installs it (`setup.py install` into a
prefix, the data files under <prefix>/share/deploy_ros), then run from that prefix alone: the
source tree is neither on sys.path nor the working directory, and the editable install's finder
comes after PYTHONPATH. Every other test runs from the source tree, where config/ sits next to
the code, so only these see a lookup that works there and nowhere else.
"""
import json
import os
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from deploy_ros.launcher.config import LIFECYCLE_MANAGER, NODE_EXECUTABLES

ROOT = Path(__file__).resolve().parents[2]
SITE_PACKAGES = Path("lib", f"python{sys.version_info.major}.{sys.version_info.minor}", "site-packages")
UP_FOR_S = 3.0
"""How long every node must stay up once all of them are in the ROS graph."""


@pytest.fixture(scope="module")
def prefix(tmp_path_factory) -> Path:
    """An install prefix filled the way colcon's ament_python build does (its setup.py steps)."""
    import subprocess

    work = tmp_path_factory.mktemp("install")
    (work / "egg").mkdir()
    result = subprocess.run(
        [sys.executable, "setup.py", "-q", "egg_info", "--egg-base", str(work / "egg"),
         "build", "--build-base", str(work / "build"),
         "install", "--prefix", str(work / "prefix"), "--record", str(work / "record"),
         "--single-version-externally-managed"],
        cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return work / "prefix"


def _files_module_at(package_dir: Path):
    """deploy_ros/model/files.py loaded from a copy in `package_dir` (a deploy_ros/ elsewhere)."""
    import importlib.util

    (package_dir / "model").mkdir(parents=True)
    copy = package_dir / "model" / "files.py"
    copy.write_text((ROOT / "deploy_ros" / "model" / "files.py").read_text())
    spec = importlib.util.spec_from_file_location("files_copy", copy)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_config_lookup_source_tree_then_the_prefix_share_else_an_error_naming_where_it_looked(tmp_path):
    source = tmp_path / "src"
    (source / "config").mkdir(parents=True)
    (source / "package.xml").write_text("<package/>")
    assert _files_module_at(source / "deploy_ros").config_path("a.yaml") == source / "config" / "a.yaml"
    installed = _files_module_at(tmp_path / "prefix" / SITE_PACKAGES / "deploy_ros")
    with pytest.raises(FileNotFoundError, match="no config directory; looked in .*prefix/share/deploy_ros/config"):
        installed.config_dir()
    installed.config_dir.cache_clear()
    (tmp_path / "prefix" / "share" / "deploy_ros" / "config").mkdir(parents=True)
    assert installed.config_path("a.yaml") == tmp_path / "prefix" / "share" / "deploy_ros" / "config" / "a.yaml"


def installed_env(ros_environ: dict, prefix: Path, *python_path: Path) -> dict:
    """The environment of a sourced install: its site-packages first, the prefix (and the venv,
    which holds deploy_ros_msgs) in AMENT_PREFIX_PATH."""
    return dict(ros_environ, PYTHONPATH=os.pathsep.join(map(str, (prefix / SITE_PACKAGES, *python_path))),
                AMENT_PREFIX_PATH=os.pathsep.join((str(prefix), sys.prefix)))


def run_python(env: dict, cwd: Path, code: str) -> dict:
    """Run `code` (which prints one JSON document) under the venv's python; the document."""
    import subprocess

    result = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, cwd=cwd,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    return json.loads(result.stdout)


def test_executables_package_xml_and_ament_marker_are_where_ros2_finds_them(prefix):
    for name in NODE_EXECUTABLES + ("deploy-ros",):
        assert (prefix / "lib" / "deploy_ros" / name).is_file(), name
    share = prefix / "share" / "deploy_ros"
    assert (share / "package.xml").is_file()
    assert (share / "launch" / "deploy.launch.py").is_file()
    assert sorted(p.name for p in (share / "config").iterdir()) == sorted(p.name for p in (ROOT / "config").iterdir())
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "deploy_ros").is_file()


def test_the_installed_package_runs_from_the_prefix_and_reads_the_installed_share(prefix, ros_environ, tmp_path):
    found = run_python(installed_env(ros_environ, prefix), tmp_path, """
        import json, sys
        import deploy_ros
        from deploy_ros.dynamics.scenes import DEFAULT_SCENES, load_scenes
        from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, load_structure
        from deploy_ros.launcher.config import DEFAULT_CONFIG, load_launch_config
        from deploy_ros.model.files import config_dir
        from deploy_ros.sequencing import DEFAULT_SEQUENCE, load_validated
        load_structure(), load_validated(DEFAULT_SEQUENCE), load_scenes(), load_launch_config(DEFAULT_CONFIG)
        print(json.dumps({"package": deploy_ros.__file__, "config_dir": str(config_dir()), "path": sys.path,
                          "files": [str(p) for p in (DEFAULT_STRUCTURE, DEFAULT_SEQUENCE, DEFAULT_SCENES,
                                                     DEFAULT_CONFIG)]}))
        """)
    assert Path(found["package"]).is_relative_to(prefix / SITE_PACKAGES)
    share_config = prefix / "share" / "deploy_ros" / "config"
    assert Path(found["config_dir"]) == share_config
    assert all(Path(path).parent == share_config for path in found["files"])
    assert str(ROOT) not in [str(Path(entry).resolve()) for entry in found["path"] if entry]


def test_every_installed_node_executable_comes_up_with_its_defaults(prefix, spawn, ros_environ, ros_node, tmp_path):
    from deploy_ros.launcher.readiness import wait_active

    env = installed_env(ros_environ, prefix)
    managed = [name for name in NODE_EXECUTABLES if name != LIFECYCLE_MANAGER]
    arguments = {LIFECYCLE_MANAGER: ["--ros-args", "-p", f"node_names:=[{','.join(managed)}]", "-p", "autostart:=true"]}
    children = {name: spawn([prefix / "lib" / "deploy_ros" / name, *arguments.get(name, [])], env=env, name=name,
                            cwd=tmp_path)
                for name in NODE_EXECUTABLES}

    def every_node_up():
        exited = {name: child.poll() for name, child in children.items() if child.poll() is not None}
        assert not exited, f"exited (name: code): {exited}\n" + "\n".join(
            f"--- {name}:\n{children[name].output()}" for name in exited)
        return set(NODE_EXECUTABLES) <= set(ros_node.node.get_node_names())

    ros_node.spin_until(every_node_up, timeout=60, what="every installed node in the ROS graph")
    end = time.monotonic() + UP_FOR_S
    ros_node.spin_until(lambda: every_node_up() and time.monotonic() > end, UP_FOR_S + 5, "nodes staying up")
    # the installed manager brings every installed node up with its defaults
    assert wait_active(ros_node.node, lambda: ros_node.executor.spin_once(timeout_sec=0.05), 60) is None


def test_installed_launch_file_names_only_what_the_installed_share_has(prefix, ros_environ, tmp_path):
    share = prefix / "share" / "deploy_ros"
    run_dir = tmp_path / "run"
    named = run_python(installed_env(ros_environ, prefix, Path(__file__).parents[1]), tmp_path, f"""
        import json
        from launch_stub import launch_arguments, load_launch_file
        description = load_launch_file({str(share / "launch" / "deploy.launch.py")!r}).generate_launch_description()
        arguments = launch_arguments(description)
        actions = description[-1].kwargs["function"](dict(arguments, run_dir={str(run_dir)!r},
                                                          start_deployment="true"))
        print(json.dumps({{"arguments": arguments,
                          "nodes": [a.kwargs for a in actions if "executable" in a.kwargs],
                          "commands": [a.kwargs["cmd"] for a in actions if "cmd" in a.kwargs]}}))
        """)
    assert named["arguments"]["config"] == str(share / "config" / "deploy_ros.yaml")
    assert named["commands"] and all(cmd[1:3] == ["-m", "deploy_ros.launcher.goal"] for cmd in named["commands"])
    for node in named["nodes"]:
        assert (prefix / "lib" / node["package"] / node["executable"]).is_file(), node
        structure, parameters, sim_time = node["parameters"]
        assert Path(structure) == share / "config" / "prototype_1p7m.yaml"
        assert Path(parameters) == run_dir / "parameters.yaml"
        assert sim_time == {"use_sim_time": False}
    files = [value for section in yaml.safe_load((run_dir / "parameters.yaml").read_text()).values()
             for key, value in section["ros__parameters"].items() if key.endswith("_file") and value]
    assert files, "the run's parameters name no file"
    for path in map(Path, files):
        assert path.is_file() and (path.is_relative_to(share) or path.is_relative_to(run_dir)), path


def test_deploy_ros_launch_from_the_install_deploys_with_the_installed_default_config(
        prefix, spawn, ros_environ, tmp_path):
    launcher = spawn([prefix / "lib" / "deploy_ros" / "deploy-ros", "launch", "--run-dir", tmp_path / "run"],
                     env=installed_env(ros_environ, prefix), name="deploy-ros launch", cwd=tmp_path)
    assert launcher.wait(timeout=150) == 0, launcher.output()
    assert str(prefix / "share" / "deploy_ros" / "config" / "deploy_ros.yaml") in launcher.output()
