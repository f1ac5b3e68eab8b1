"""The ros2msg schema text builder: rosbag2's layout, and every recorded type decodes with it."""
import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message

from deploy_ros.model import topics
from deploy_ros.nodes.recorder import ROSOUT, message_class
from deploy_ros.recording.schema import (
    DELIMITER, DefinitionNotFoundError, field_types, load_installed_definition, message_definition,
    split_type_name)
from ros_values import fill, to_plain

FAKE_DEFINITIONS = {
    ("pkg", "msg", "Root"): "# root\nuint8 A=1\nZeta z\nother_pkg/Leaf[] leaves\nAlpha[<=4] alphas\nstring s\n",
    ("pkg", "msg", "Alpha"): "other_pkg/Leaf leaf\nfloat64 x\n",
    ("pkg", "msg", "Zeta"): "int32 z  # a comment naming fake_pkg/Type\n",
    ("other_pkg", "msg", "Leaf"): "Twig t\n",
    ("other_pkg", "msg", "Twig"): "bool b\n",
}


def fake_load(package, kind, name):
    return FAKE_DEFINITIONS[(package, kind, name)]


def section(name):
    return f"\n{DELIMITER}\nMSG: {name}\n"


def test_field_types_resolve_relative_names_skip_primitives_constants_and_comments():
    text = ("# header comment Foo/Bar\nuint8 ARM=1\nstd_msgs/Header header\nSquare[<=64] squares\n"
            "geometry_msgs/Point[8] points\nuint8[<=32] tag\nstring<=10 name\n  Square again\n")
    assert field_types(text, "my_pkg") == ["geometry_msgs/Point", "my_pkg/Square", "std_msgs/Header"]


def test_dependencies_follow_depth_first_in_sorted_order_each_once():
    text = message_definition("pkg/msg/Root", fake_load)
    assert text == (FAKE_DEFINITIONS[("pkg", "msg", "Root")]
                    + section("other_pkg/Leaf") + "Twig t\n"
                    + section("other_pkg/Twig") + "bool b\n"
                    + section("pkg/Alpha") + FAKE_DEFINITIONS[("pkg", "msg", "Alpha")]
                    + section("pkg/Zeta") + FAKE_DEFINITIONS[("pkg", "msg", "Zeta")])


def test_installed_structure_configuration_has_every_nested_type_once():
    text = message_definition("deploy_ros_msgs/msg/StructureConfiguration")
    assert text.startswith(load_installed_definition("deploy_ros_msgs", "msg", "StructureConfiguration"))
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: deploy_ros_msgs/ReleaseEnvelope", "MSG: builtin_interfaces/Time",
                       "MSG: deploy_ros_msgs/SquareConfiguration", "MSG: geometry_msgs/Point", "MSG: std_msgs/Header"]
    assert text.count(DELIMITER) == len(headers)


@pytest.mark.parametrize("topic", topics.TOPICS + (ROSOUT,), ids=lambda t: t.name)
def test_every_recorded_type_decodes_cdr_from_rclpy_with_its_schema(topic):
    cls = message_class(topic.type)
    original = fill(cls, seed=1)
    schema = Schema(id=1, name=topic.type, encoding="ros2msg", data=message_definition(topic.type).encode())
    decoded = DecoderFactory().decoder_for("cdr", schema)(serialize_message(original))
    assert plain_decoded(decoded) == byte_fields_as_ints(to_plain(original))


def byte_fields_as_ints(value):
    """rclpy gives a `byte` field as a 1-byte bytes object; mcap_ros2 decodes it as an int."""
    if isinstance(value, dict):
        return {key: byte_fields_as_ints(item) for key, item in value.items()}
    if isinstance(value, list):
        return [byte_fields_as_ints(item) for item in value]
    return value[0] if isinstance(value, bytes) and len(value) == 1 else value


def plain_decoded(value):
    """Nested builtins of an mcap_ros2 decoded message (byte arrays as lists of ints)."""
    if hasattr(value, "__slots__") and hasattr(value, "_type"):
        return {name: plain_decoded(getattr(value, name)) for name in value.__slots__}
    if isinstance(value, (bytes, list, tuple)):
        return [plain_decoded(item) for item in value]
    return value


def test_unknown_type_names_where_it_looked():
    with pytest.raises(DefinitionNotFoundError, match=r"deploy_ros_msgs/msg/NoSuchThing.*NoSuchThing\.msg"):
        message_definition("deploy_ros_msgs/msg/NoSuchThing")


@pytest.mark.parametrize("name", ["Header", "a/b/c/d", "pkg/msg/", "1pkg/Name", ""])
def test_malformed_type_name_is_refused(name):
    with pytest.raises(ValueError, match="is not a ROS type name"):
        split_type_name(name)
