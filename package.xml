<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>deploy_ros</name>
  <version>0.1.0</version>
  <description>
    Sequencer, kinematic predictor and divergence monitor for the sequentially controlled
    staged deployment of an ultra-thin shell structure, with mock hairpin actuators, coil
    mechanism and structure simulator. Interfaces: deploy_ros_msgs, docs/interfaces.md.
  </description>
  <maintainer email="deploy-ros@example.com">deploy_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Everything deploy_ros/ and launch/ import (test/project/test_packaging.py checks it against the
       imports), as rosdep keys. mpmath has no key: requirements-no-rosdep.txt (pip). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>deploy_ros_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- launch/deploy.launch.py start_deployment:=true runs `ros2 action send_goal` -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-cryptography</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
