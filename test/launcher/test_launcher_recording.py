"""deploy-ros launch and the recorder: the run's parameters give the recorder its file and what to
embed; the live status line shows the release's progress and every actuator's state."""
from pathlib import Path

from deploy_ros.launcher import config as launch_config
from deploy_ros.launcher.display import Progress, actuator_text, status_line

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = ROOT / "config" / "deploy_ros.yaml"


def test_the_recorder_gets_the_run_file_and_the_files_to_embed(tmp_path):
    config = launch_config.load_launch_config(DEFAULT_CONFIG)
    assert config.nodes[0] == launch_config.NodeSpec("recorder", "recorder")  # first: it hears every node start
    recording = tmp_path / "prototype_1p7m-20260101T000000Z.mcap"
    params = launch_config.run_parameters(config, tmp_path, None, recording)["recorder"]["ros__parameters"]
    assert params["output_path"] == str(recording)
    assert params["config_file"] == str(DEFAULT_CONFIG)
    assert params["structure_file"] == str(ROOT / "config" / "prototype_1p7m.yaml")
    assert params["sequence_file"] == config.parameter("sequencer", "sequence_file")
    without = launch_config.run_parameters(config, tmp_path, None)["recorder"]["ros__parameters"]
    assert without["output_path"] == ""  # ros2 launch: the recorder names the file itself


def test_recorder_parameters_set_in_the_configuration_are_kept(tmp_path):
    config = launch_config.load_launch_config(DEFAULT_CONFIG)
    config.parameters["recorder"] = {"output_path": "/data/trial.mcap", "config_file": "/data/other.yaml"}
    params = launch_config.run_parameters(config, tmp_path, None, tmp_path / "x.mcap")["recorder"]["ros__parameters"]
    assert params["output_path"] == "/data/trial.mcap" and params["config_file"] == "/data/other.yaml"


def test_status_line_shows_release_progress_and_every_actuator():
    progress = Progress(state=2, stage=2, step_index=1, step_count=4, step_id="release_set1", step_kind="release",
                        step_progress=0.634, divergence_level=0,
                        actuators={f"set1_arm{a}": ("set1", 3) for a in range(4)}
                        | {"set2_arm0": ("set2", 0), "set2_arm1": ("set2", 4)})
    line = status_line(progress, 5.0)
    assert "step 2/4 release_set1" in line and "release 63%" in line
    assert "actuators set1 4 RELEASED; set2 1 SAFE, 1 FAULT (set2_arm1)" in line
    assert actuator_text({}) == "actuators -"


def test_no_new_status_line_while_the_sequencer_is_unheard():
    waiting = Progress()
    before = waiting.key()
    waiting.actuators["set1_arm0"] = ("set1", 0)
    waiting.divergence_level = 3
    assert waiting.key() == before
