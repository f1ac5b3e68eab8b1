"""docs/interfaces.md (the interface control document) agrees with the code and msg_defs/.

(a) every .msg/.srv/.action file appears under "## Definitions" with its exact text, and the
    document defines nothing that has no file;
(b) every topic, service and action of deploy_ros.model.topics is a row of the document's tables
    with the same type, QoS, rate, publishers/server and subscribers/clients, and the tables
    have no row the code lacks;
(c) the publishers and subscribers of every topic are what the code creates: each executable of
    deploy_ros (launcher.config.NODE_EXECUTABLES) and the launcher's session are started in-process
    with their defaults and asked for their endpoints (rclpy's Node.publishers/subscriptions), so
    an endpoint made in a loop or a helper counts too; only flight_software is taken on trust.
"""

import importlib
import io
import pathlib
import re

import pytest

from deploy_ros.launcher.config import LAUNCHER, NODE_EXECUTABLES
from deploy_ros.model import topics

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOC_PATH = ROOT / "docs" / "interfaces.md"
MSG_DEFS = ROOT / "msg_defs"
PACKAGE = "deploy_ros_msgs"
KINDS = ("msg", "srv", "action")

_DEFINITION = re.compile(
    r"^### `(?P<type>[\w/]+)`\n\n```[a-z]*\n(?P<text>.*?)^```$", re.MULTILINE | re.DOTALL)


def _doc() -> str:
    return DOC_PATH.read_text(encoding="utf-8")


def _interface_files() -> dict:
    return {f"{PACKAGE}/{kind}/{path.stem}": path
            for kind in KINDS for path in sorted((MSG_DEFS / kind).glob(f"*.{kind}"))}


def _definitions() -> dict:
    section = _doc().split("\n## Definitions\n", 1)
    assert len(section) == 2, f"{DOC_PATH} has no '## Definitions' section"
    found = {}
    for match in _DEFINITION.finditer(section[1]):
        assert match["type"] not in found, f"{match['type']} is defined twice in the document"
        found[match["type"]] = match["text"]
    return found


def _tables() -> dict:
    """First header cell ('Topic', 'Service', 'Action') -> list of rows as {column: cell}."""
    tables, header = {}, None
    for line in _doc().splitlines() + [""]:
        if not line.startswith("|"):
            header = None
            continue
        cells = [cell.strip().strip("`").strip() for cell in line.strip().strip("|").split("|")]
        if header is None:
            header = [cell.lower() for cell in cells]
            rows = tables.setdefault(cells[0], [])
        elif not all(set(cell) <= set("-: ") for cell in cells):
            assert len(cells) == len(header), f"table row with {len(cells)} cells: {line}"
            rows.append(dict(zip(header, cells)))
    return tables


def _names(cell: str) -> tuple:
    return tuple(name.strip() for name in cell.split(",") if name.strip())


def _qos(row) -> topics.QosSpec:
    return topics.QosSpec(row["reliability"], row["durability"], int(row["depth"]))


def _rows_by_name(title: str, column: str) -> dict:
    rows = _tables().get(title)
    assert rows, f"{DOC_PATH} has no table whose first column is {title!r}"
    by_name = {row[column]: row for row in rows}
    assert len(by_name) == len(rows), f"a {column} appears twice in the {title} table"
    return by_name


def test_every_interface_file_is_in_the_document_verbatim():
    files, definitions = _interface_files(), _definitions()
    assert files, f"no interface files under {MSG_DEFS}"
    for type_name, path in files.items():
        assert type_name in definitions, f"{type_name} ({path}) is missing from {DOC_PATH}"
        assert definitions[type_name] == path.read_text(encoding="utf-8"), (
            f"the definition of {type_name} in {DOC_PATH} differs from {path}; copy the file's "
            f"text into its ```text block")
    extra = sorted(set(definitions) - set(files))
    assert not extra, f"{DOC_PATH} defines types that have no file in {MSG_DEFS}: {extra}"


def test_every_topic_is_documented_with_its_type_and_qos():
    rows = _rows_by_name("Topic", "topic")
    for topic in topics.TOPICS:
        assert topic.name in rows, f"topic {topic.name} is missing from {DOC_PATH}"
        row = rows[topic.name]
        assert row["type"] == topic.type, topic.name
        assert _qos(row) == topic.qos, topic.name
        assert row["rate"] == topic.rate, topic.name
        assert _names(row["publishers"]) == topic.publishers, topic.name
        assert _names(row["subscribers"]) == topic.subscribers, topic.name
    extra = sorted(set(rows) - {topic.name for topic in topics.TOPICS})
    assert not extra, f"topics documented but not in deploy_ros/model/topics.py: {extra}"


@pytest.mark.parametrize("title, items", [
    ("Service", topics.SERVICES),
    ("Action", topics.ACTIONS),
])
def test_every_service_and_action_is_documented(title, items):
    rows = _rows_by_name(title, title.lower())
    for item in items:
        assert item.name in rows, f"{title.lower()} {item.name} is missing from {DOC_PATH}"
        row = rows[item.name]
        assert row["type"] == item.type, item.name
        assert row["server"] == item.server, item.name
        assert _names(row["clients"]) == item.clients, item.name
        assert _qos(row) == topics.SERVICES_DEFAULT_QOS, item.name
    extra = sorted(set(rows) - {item.name for item in items})
    assert not extra, f"{title.lower()}s documented but not in deploy_ros/model/topics.py: {extra}"


def test_every_custom_type_in_the_topic_table_has_a_file():
    files = _interface_files()
    for item in topics.TOPICS + topics.SERVICES + topics.ACTIONS:
        if item.type.startswith(PACKAGE + "/"):
            assert item.type in files, f"{item.name} uses {item.type}, which has no file"


def test_every_message_is_used_by_a_topic_or_nested():
    """A message file nobody publishes or embeds is dead interface."""
    files = _interface_files()
    used = {topic.type for topic in topics.TOPICS}
    nested = set()
    for path in files.values():
        nested.update(re.findall(rf"^(?:{PACKAGE}/)?([A-Z]\w*)\b", path.read_text(), re.MULTILINE))
    for type_name in files:
        kind, name = type_name.split("/")[1:]
        if kind == "msg":
            assert type_name in used or name in nested, f"{type_name} is used nowhere"


EXTERNAL = ("flight_software",)
"""Publishers and subscribers of the topic table that are not code of this package."""


def _node_class(executable: str):
    """The rclpy Node subclass that deploy_ros.nodes.<executable> runs."""
    from rclpy.node import Node

    module = importlib.import_module(f"deploy_ros.nodes.{executable}")
    classes = [c for c in vars(module).values()
               if isinstance(c, type) and issubclass(c, Node) and c.__module__ == module.__name__]
    assert len(classes) == 1, f"deploy_ros.nodes.{executable} defines {len(classes)} Node classes"
    return classes[0]


@pytest.fixture
def endpoints_in_code(ros_domain_id, tmp_path):
    """{node name: (topics it publishes, topics it subscribes)} of every executable and the
    launcher, started in one default context with their default parameters (the journal and the
    recording in tmp_path, the recorder not reniced, the lifecycle manager given a node) and
    configured."""
    import rclpy
    import yaml
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import get_default_context

    from deploy_ros.launcher.display import Display
    from deploy_ros.launcher.session import DeploymentSession

    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({
        "sequencer": {"ros__parameters": {"journal_dir": str(tmp_path / "journal")}},
        "recorder": {"ros__parameters": {"output_path": str(tmp_path / "run.mcap"), "niceness": 0}},
        "lifecycle_manager": {"ros__parameters": {"node_names": ["sequencer"]}}}))
    rclpy.init(args=["--ros-args", "--params-file", str(params)], domain_id=ros_domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    nodes, session = [], None
    try:
        for executable in NODE_EXECUTABLES:
            nodes.append(_node_class(executable)())
            nodes[-1].trigger_configure()  # a managed node makes its endpoints when configured
        session = DeploymentSession(get_default_context(), Display(io.StringIO(), is_tty=False))
        yield {node.get_name(): ({p.topic_name for p in node.publishers}, {s.topic_name for s in node.subscriptions})
               for node in nodes + [session.client.node]}
    finally:
        if session is not None:
            session.close()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def test_every_topics_publishers_and_subscribers_are_what_the_nodes_create(endpoints_in_code):
    assert set(endpoints_in_code) == set(NODE_EXECUTABLES) | {LAUNCHER}
    wrong = []
    for topic in topics.TOPICS:
        for column, index in (("publishers", 0), ("subscribers", 1)):
            listed = getattr(topic, column)
            unknown = set(listed) - set(endpoints_in_code) - set(EXTERNAL)
            if unknown:
                wrong.append(f"{topic.name} {column}: {sorted(unknown)} is no node of deploy_ros nor external")
            in_code = {name for name, found in endpoints_in_code.items() if topic.name in found[index]}
            if in_code != set(listed) - set(EXTERNAL):
                wrong.append(f"{topic.name} {column}: the code has {sorted(in_code)}, "
                             f"deploy_ros/model/topics.py lists {sorted(set(listed) - set(EXTERNAL))}")
    assert not wrong, "the topic table is not what the nodes do:\n" + "\n".join(wrong)
