"""A stand-in for the launch packages of a full ROS install (no wheels of launch / launch_ros
exist): just enough to run launch/deploy.launch.py's generate_launch_description and its
OpaqueFunction. Every action records its arguments; a launch context is a dict of the launch
arguments."""
import importlib.util
import sys
import types


class Action:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


_actions = types.SimpleNamespace(**{name: Action for name in (
    "DeclareLaunchArgument", "ExecuteProcess", "OpaqueFunction", "RegisterEventHandler", "SetEnvironmentVariable",
    "Shutdown")})

MODULES = {
    "launch": types.SimpleNamespace(LaunchDescription=lambda actions: list(actions)),
    "launch.actions": _actions,
    "launch.event_handlers": types.SimpleNamespace(OnProcessExit=Action),
    "launch.substitutions": types.SimpleNamespace(LaunchConfiguration=LaunchConfiguration),
    "launch_ros": types.SimpleNamespace(),
    "launch_ros.actions": types.SimpleNamespace(Node=Action),
}


def load_launch_file(path, setitem=sys.modules.__setitem__):
    """The launch file at `path` as a module, the stand-ins put in sys.modules with `setitem`
    (a test passes monkeypatch's, so that they are removed after it)."""
    for name, module in MODULES.items():
        setitem(name, module)
    spec = importlib.util.spec_from_file_location("deploy_launch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def launch_arguments(description) -> dict:
    """{name: default} of the DeclareLaunchArgument actions of a launch description."""
    return {action.args[0]: action.kwargs["default_value"] for action in description
            if "default_value" in action.kwargs}
