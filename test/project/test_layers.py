"""Imports go only downward: every package of deploy_ros imports its own layer or the layers
below it (docs/architecture.md lists them), packages do not import each other in a cycle, and
only the ROS-facing packages import the ROS client libraries; every test file sits in the folder
of its layer."""
import ast
import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "deploy_ros"
ARCHITECTURE = ROOT / "docs" / "architecture.md"

ROS_MODULES = {"rclpy", "deploy_ros_msgs", "builtin_interfaces", "geometry_msgs", "std_msgs", "rcl_interfaces",
               "lifecycle_msgs", "launch", "launch_ros"}
"""Top-level modules that need a ROS installation (rclpy and generated interface packages)."""

ROS_PACKAGES = {"nodes", "launcher", "soak", "cli"}
"""The packages docs/architecture.md allows to import ROS_MODULES."""


def layers() -> dict[str, int]:
    """{package: layer} of the table in docs/architecture.md."""
    table = {}
    for line in ARCHITECTURE.read_text().splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) >= 2 and re.match(r"\d+ ", cells[0]):
            for package in re.findall(r"`(\w+)`", cells[1]):
                table[package] = int(cells[0].split()[0])
    return table


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in a file, relative ones resolved; for
    `from X import name` both X and X.name (name may be a submodule)."""
    module = module_name(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([node.module] if node.module else []))
            found.append((node.lineno, base))
            found += [(node.lineno, f"{base}.{alias.name}") for alias in node.names]
    return found


def package_of(module: str) -> str | None:
    """The deploy_ros package of a module name (None outside deploy_ros, "" for deploy_ros itself)."""
    parts = module.split(".")
    if parts[0] != "deploy_ros":
        return None
    return parts[1] if len(parts) > 1 else ""


def package_imports() -> dict[str, dict[str, list[str]]]:
    """{package: {imported package: ["file:line", ...]}} across deploy_ros, self-imports left out."""
    graph: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    for path in sorted(PACKAGE.rglob("*.py")):
        source = package_of(module_name(path))
        for line, name in imported(path):
            target = package_of(name)
            where = f"{path.relative_to(ROOT)}:{line}"
            if target and target != source and (PACKAGE / target).is_dir() and where not in graph[source][target]:
                graph[source][target].append(where)
    return graph


def test_every_package_has_a_layer():
    table = layers()
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    assert packages == set(table), f"missing from docs/architecture.md: {sorted(packages - set(table))}; " \
                                   f"listed but absent: {sorted(set(table) - packages)}"
    assert [p.name for p in PACKAGE.glob("*.py")] == ["__init__.py"], "every module belongs to a package"


def test_imports_go_only_downward():
    table = layers()
    upward = [f"{where}: {source} (layer {table[source]}) imports {target} (layer {table[target]})"
              for source, targets in package_imports().items() for target, places in targets.items()
              for where in places if table[target] > table[source]]
    assert not upward, "\n".join(upward)


def test_packages_import_each_other_without_a_cycle():
    graph = package_imports()
    cycles = [f"{a} <-> {b}: {graph[a][b][0]} and {graph[b][a][0]}"
              for a in graph for b in graph[a] if a < b and a in graph.get(b, {})]
    assert not cycles, "\n".join(cycles)
    done, visiting = set(), []

    def visit(package):
        assert package not in visiting, "import cycle: " + " -> ".join(visiting[visiting.index(package):] + [package])
        if package not in done:
            visiting.append(package)
            for target in graph.get(package, {}):
                visit(target)
            visiting.pop()
            done.add(package)

    for package in list(graph):
        visit(package)


def test_only_the_ros_facing_packages_import_ros():
    offending = [f"{path.relative_to(ROOT)}:{line}: {name}"
                 for path in sorted(PACKAGE.rglob("*.py")) if package_of(module_name(path)) not in ROS_PACKAGES
                 for line, name in imported(path) if name.split(".")[0] in ROS_MODULES]
    assert not offending, "\n".join(offending)


def test_offline_report_loads_no_rclpy():
    code = ("import sys, deploy_ros.cli.report, deploy_ros.recording.report, deploy_ros.recording.run_record; "
            "sys.exit('rclpy' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], cwd=ROOT).returncode == 0


FUNCTION_LINES = 80
"""The longest a function of deploy_ros may be, docstring included: one that is longer does more than one thing."""


def test_no_function_is_longer_than_the_limit():
    long = [f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for path in sorted(PACKAGE.rglob("*.py")) for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > FUNCTION_LINES]
    assert long == []


TESTS = ROOT / "test"


def layer_folders() -> dict[str, int | None]:
    """{folder: layer, or None for one that may import any layer} of docs/architecture.md's tests table."""
    table = {}
    for line in ARCHITECTURE.read_text().splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        folder = re.fullmatch(r"`test/(\w+)/`", cells[0])
        if folder and len(cells) >= 2:
            table[folder.group(1)] = int(cells[1]) if cells[1].isdigit() else None
    return table


def test_every_test_sits_in_the_folder_of_the_highest_layer_it_imports():
    table, layer_of = layer_folders(), layers()
    assert sorted(table) == sorted(p.name for p in TESTS.iterdir() if p.is_dir() and p.name not in ("data", "__pycache__"))
    assert [p.name for p in TESTS.glob("test_*.py")] == [], "a test file belongs to a layer folder"
    misplaced = []
    for folder in (name for name, layer in table.items() if layer is not None):
        for path in sorted((TESTS / folder).glob("test_*.py")):
            imports = {layer_of[package_of(name)]: f"{line}: {name}" for line, name in sorted(imported(path), reverse=True)
                       if package_of(name) in layer_of}
            if imports and max(imports) != table[folder]:
                misplaced.append(f"{path.relative_to(ROOT)}:{imports[max(imports)]} is layer {max(imports)}, "
                                 f"its folder {folder} layer {table[folder]}")
    assert misplaced == [], "\n".join(misplaced)
