"""deploy_ros: sequencing, kinematic prediction and divergence monitoring for the staged
deployment of an ultra-thin shell structure, as ROS 2 nodes over pure-Python cores.

The interface (topics, services, action, QoS) is described in deploy_ros.model.topics and
docs/interfaces.md; the message definitions live in the deploy_ros_msgs package (msg_defs/).
"""
