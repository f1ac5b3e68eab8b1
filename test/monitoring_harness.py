"""What the monitor tests share: the default deployment's timeline and admissible paths, and its steps' indices."""
from deploy_ros.kinematics.structure_file import DEFAULT_STRUCTURE, load_structure
from deploy_ros.prediction.path import AdmissiblePaths
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated

TIMELINE = DeploymentTimeline(load_structure(DEFAULT_STRUCTURE)[0], load_validated(DEFAULT_SEQUENCE).steps, 2.0)
PATHS = AdmissiblePaths(TIMELINE)
UNCOIL, SET1 = 0, 1
