"""The glossary of docs/architecture.md holds: retired names stay gone, the files it names exist,
and nothing refers to issue numbers."""
import ast
import re
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SEARCHED = ("deploy_ros", "docs", "test", "tools", "launch", "config", "msg_defs", "README.md", "setup.py",
            "setup.cfg", "Makefile", "package.xml")
SUFFIXES = {".py", ".md", ".yaml", ".cfg", ".msg", ".srv", ".action", ".xml", ""}

RETIRED = {
    r"\bDeploymentPlan\b": "DeploymentTimeline",
    r"prediction[./]plan\b": "prediction.timeline",
    r"\bdeclare_plan\b": "declare_timeline",
    r"kinematics[./]config\b": "kinematics.structure_file",
    r"\bCONFIGURATION_METADATA\b": "LAUNCH_CONFIG_METADATA",
    r"\bStepEnvelope\b|\bscheme_envelope\b": "StepExtremes, scheme_extremes",
    r"\binterface plan\b|\btopic plan\b": "the topic table",
    r"\brelease_set\b(?!\{)": "hairpin_set",
    r"\btimeline_chart\b|\bTIMELINE_LANES\b|\btimeline\.png\b": "chronology_chart, CHRONOLOGY_LANES, chronology.png",
    r"\bStepProgress\.(NOT_STARTED|CONFIRM|SAFED|ARMING|FIRING|COIL_COMMANDED|SETTLING)\b|\bSTAGE_OF_PROGRESS\b":
        "StepAwaits (what the sequencer's step awaits; StepProgress is the timeline's)",
    r"nodes[./](translate|convert|runner)\b": "nodes.sequencing_msgs, nodes.configuration_msgs, nodes.node_main",
    r"launcher[./](operator|progress)\b": "launcher.operator_key, launcher.display",
    r"sequencing[./](durable|follower)\b": "model.durable, model.sequence_state",
    r"\bHMAC tag": "signature (Ed25519)",
}
"""Retired name (regex) -> the name that replaced it."""

RETIRED_FILES = ("deploy_ros/prediction/plan.py", "deploy_ros/kinematics/config.py")


def searched_files():
    for name in SEARCHED:
        path = ROOT / name
        for file in ([path] if path.is_file() else sorted(path.rglob("*"))):
            if file.is_file() and file.suffix in SUFFIXES and file != Path(__file__).resolve() \
                    and "__pycache__" not in file.parts:
                yield file


def occurrences(pattern: str, flags: int = 0) -> list[str]:
    found = []
    for file in searched_files():
        for number, line in enumerate(file.read_text(errors="replace").splitlines(), 1):
            if re.search(pattern, line, flags):
                found.append(f"{file.relative_to(ROOT)}:{number}: {line.strip()}")
    return found


@pytest.mark.parametrize("pattern", RETIRED)
def test_a_retired_name_is_gone(pattern):
    assert not occurrences(pattern), f"say {RETIRED[pattern]}:\n" + "\n".join(occurrences(pattern))


def test_retired_files_are_gone():
    assert [name for name in RETIRED_FILES if (ROOT / name).exists()] == []


def test_every_file_the_glossary_names_exists():
    text = (ROOT / "docs" / "architecture.md").read_text()
    glossary = text[text.index("## Glossary"):]
    named = re.findall(r"`((?:deploy_ros|docs|config|msg_defs)/[^`]*)`", glossary)
    assert len(named) > 20
    assert [name for name in named if not (ROOT / name).exists()] == []


def test_nothing_refers_to_an_issue_number():
    assert not occurrences(r"issue ?#?[0-9]+", re.IGNORECASE)


def test_no_class_name_is_defined_twice():
    """A class name means one thing in deploy_ros: two classes of one name are two meanings."""
    defined = defaultdict(list)
    for path in sorted((ROOT / "deploy_ros").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ClassDef):
                defined[node.name].append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert {name: places for name, places in defined.items() if len(places) > 1} == {}
