"""`ros2 launch deploy_ros deploy.launch.py [config:=FILE] [run_dir:=DIR] [use_sim_time:=true]
[start_deployment:=true]` on a full ROS 2 install.

Starts the same node processes with the same parameter files as `deploy-ros launch`: the nodes
listed in the configuration's `launcher` section (default: the package's config/deploy_ros.yaml),
each given launcher.structure_file and then the run's parameter file (paths resolved, the
sequencer's journal in <run_dir>/journal, and a fresh keystore <run_dir>/keys per run when
launcher.authenticate is true), and use_sim_time. DDS stays on loopback
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). Every node is a managed (lifecycle) node: the
configuration's lifecycle_manager configures and activates them in order, and is ACTIVE once all
are (`ros2 lifecycle get /lifecycle_manager`).

A node that exits ends the launch with a non-zero exit code, as `deploy-ros launch` stops when a
node dies. (Jazzy's launch exits non-zero only on an error, so the handler raises one.)

start_deployment:=true also sends the goal signed with the run's operator key, once the
sequencer's action server is up (`python -m deploy_ros.launcher.goal --run-dir RUN_DIR`: an
unsigned `ros2 action send_goal` is refused when the run authenticates), and ends the launch when
the goal is finished: exit 0 when deployed, non-zero when not or when the goal could not be sent;
the sequencer waits its start_timeout_s for every node to report. Otherwise send that goal
yourself, or use `deploy-ros launch`, which waits for every node, shows progress and exits 0 only
once deployed.
"""
import sys
import tempfile
from pathlib import Path

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument, ExecuteProcess, OpaqueFunction, RegisterEventHandler, SetEnvironmentVariable, Shutdown)
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from deploy_ros.launcher.config import DEFAULT_CONFIG, create_run_keystore, load_launch_config, write_run_parameters


def _flag(context, name: str) -> bool:
    value = LaunchConfiguration(name).perform(context).strip().lower()
    if value not in ("true", "false"):
        raise ValueError(f"launch argument {name}:={value!r} must be true or false")
    return value == "true"


def _node_exited(event, context):
    """Any node exiting outside a shutdown ends the launch, non-zero."""
    if not context.is_shutdown:
        raise RuntimeError(f"node process {event.action.name} exited with code {event.returncode}; "
                           "ending the launch")


def _goal_exited(event, context):
    """The goal sender ending ends the launch; non-zero when the deployment did not complete or the
    goal could not be sent."""
    if event.returncode != 0:
        raise RuntimeError(f"{event.action.name} exited with code {event.returncode}; ending the launch")
    return [Shutdown(reason="the run_deployment goal is finished")]


def _nodes(context, *args, **kwargs):
    config = load_launch_config(LaunchConfiguration("config").perform(context))
    run_dir = LaunchConfiguration("run_dir").perform(context)
    run_dir = Path(run_dir) if run_dir else Path(tempfile.mkdtemp(prefix="deploy-ros-run-"))
    run_dir.mkdir(parents=True, exist_ok=True)
    parameters = write_run_parameters(config, run_dir, create_run_keystore(config, run_dir))
    sim_time = {"use_sim_time": _flag(context, "use_sim_time")}
    nodes = [Node(package="deploy_ros", executable=spec.executable, name=spec.name, output="screen",
                  parameters=[str(config.structure_file), str(parameters), sim_time],
                  additional_env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
             for spec in config.nodes]
    actions = nodes + [RegisterEventHandler(OnProcessExit(target_action=node, on_exit=_node_exited))
                       for node in nodes]
    if _flag(context, "start_deployment"):
        goal = ExecuteProcess(cmd=[sys.executable, "-m", "deploy_ros.launcher.goal", "--run-dir", str(run_dir)],
                              name="run_deployment", output="screen",
                              additional_env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
        actions += [goal, RegisterEventHandler(OnProcessExit(target_action=goal, on_exit=_goal_exited))]
    return actions


def generate_launch_description():
    return LaunchDescription([
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        DeclareLaunchArgument("config", default_value=str(DEFAULT_CONFIG),
                              description="launch configuration (ROS parameter file with a launcher section)"),
        DeclareLaunchArgument("run_dir", default_value="",
                              description="directory for the run's parameters, keystore and journal (default: new temp dir)"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="every node on the /clock of a simulator"),
        DeclareLaunchArgument("start_deployment", default_value="false",
                              description="send the run_deployment goal and end the launch when it is finished"),
        OpaqueFunction(function=_nodes),
    ])
