"""Run records: every topic of a deployment in an MCAP file (ROS 2 profile), and reading it back.

schema: the complete `ros2msg` definition of a message type, as rosbag2 writes it;
writer: RunWriter, the MCAP file of one run, written from its own thread;
run_record: a recording read back with the standard reader into plain arrays for the report;
analysis, run_charts, report: the run report (HTML and charts) of one or more recordings.
The ROS node that subscribes and feeds RunWriter is deploy_ros.nodes.recorder.
"""
