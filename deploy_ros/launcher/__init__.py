"""`deploy-ros launch`'s machinery: the launch configuration (config), the process supervisor and
node table (processes), the operator's client (client, requests, operator), the readiness wait
(readiness), one run (deployment), its live display (session, progress) and the goal sender (goal).
config, processes, operator and progress need no ROS."""
