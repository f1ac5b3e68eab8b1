"""What a ROS 2 install reads of the package: setup.py's entry points, package.xml (every
import declared with its rosdep key) and the interface package's package.xml. The install
itself, as colcon does it, is test_installed_layout.py."""

import ast
import pathlib
import sys
import xml.etree.ElementTree as ElementTree

from deploy_ros.launcher.config import NODE_EXECUTABLES

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_entry_points_name_every_node():
    setup_py = (ROOT / "setup.py").read_text()
    for name in NODE_EXECUTABLES:
        assert f'"{name}"' in setup_py, name


def _package(path):
    root = ElementTree.parse(path).getroot()
    assert root.tag == "package" and root.get("format") == "3", path
    return root


# Top-level modules that are not ROS packages of the same name: their rosdep key, or None for
# the ones without a key (pip: requirements-no-rosdep.txt; PyPI name = module name).
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
               "matplotlib": "python3-matplotlib", "mpl_toolkits": "python3-matplotlib",
               "mcap": "mcap-ros2-support", "mcap_ros2": "mcap-ros2-support", "mpmath": None,
               "cryptography": "python3-cryptography"}


def _imported_modules() -> set[str]:
    """Top-level modules imported anywhere in deploy_ros/ and launch/, and the packages of the
    interface types (the recorder and the soak import those by name)."""
    from deploy_ros.model import topics

    modules = {kind.type.split("/")[0] for kind in topics.TOPICS + topics.SERVICES + topics.ACTIONS}
    for path in [*(ROOT / "deploy_ros").rglob("*.py"), *(ROOT / "launch").glob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                modules.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                modules.add(node.module.split(".")[0])
    return modules - set(sys.stdlib_module_names) - {"deploy_ros"}


def test_package_xml_declares_every_import_with_its_rosdep_key_and_nothing_else():
    top = _package(ROOT / "package.xml")
    assert top.findtext("name") == "deploy_ros"
    assert top.findtext("export/build_type") == "ament_python"
    imported = _imported_modules()
    needed = {ROSDEP_KEYS.get(module, module) for module in imported} - {None}
    declared = [element.text for element in top.findall("exec_depend")]
    assert len(declared) == len(set(declared)), declared
    assert not top.findall("depend") and not top.findall("build_depend"), "pure Python: exec_depend only"
    assert sorted(needed - set(declared)) == [], "imported but not in package.xml (a new library? map it above)"
    assert sorted(set(declared) - needed) == [], "in package.xml but not imported"
    without_key = {module for module in imported if module in ROSDEP_KEYS and ROSDEP_KEYS[module] is None}
    pinned = dict(line.split("==") for line in (ROOT / "requirements.lock").read_text().splitlines()
                  if "==" in line and not line.startswith("#"))
    extra = [line for line in (ROOT / "requirements-no-rosdep.txt").read_text().splitlines()
             if line and not line.startswith("#")]
    assert extra == [f"{name}=={pinned[name]}" for name in sorted(without_key)]


def test_msgs_package_xml():
    msgs = _package(ROOT / "msg_defs" / "package.xml")
    assert msgs.findtext("name") == "deploy_ros_msgs"
    assert msgs.findtext("export/build_type") == "ament_cmake"
    assert msgs.findtext("member_of_group") == "rosidl_interface_packages"
    assert {"builtin_interfaces", "std_msgs", "geometry_msgs", "action_msgs"} <= {
        element.text for element in msgs.findall("depend")}
