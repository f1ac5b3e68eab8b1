"""ROS 2 nodes of deploy_ros: thin rclpy shells over the pure-Python cores.

Each node module exposes ``main()`` (console entry point, see setup.py). Nothing below this
package imports rclpy; above it only launcher, soak and cli do (docs/architecture.md).
"""
