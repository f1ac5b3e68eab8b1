"""The monitor against structures that are not the model, over real DDS (`deploy-ros launch`): a
structure twice as fast or twice as slow as the predictor's 2 s release, or timed by its own
dynamics, deploys with no WARN or FATAL, and the predictor learns its time scale, also at the
levels the scene table gives it by default; a stuck hairpin of set 1 on a structure 1.5 times
slower than predicted still stops the deployment before set 2 is fired."""
import pytest

from system_harness import ALL_ACTUATORS, launch, observe, run_to_exit, system_config

NOT_OK = (1, 2)  # DivergenceReport WARN, FATAL


DEFAULT_LEVELS = {"level": "", "envelope_level": ""}
"""The predictor's levels from config/scenes.yaml (the reference in flight), not the harness's nominal path."""


@pytest.mark.parametrize("plant, predictor, time_scale", [
    ({"release_duration_s": 1.0}, {}, (0.4, 0.6)),
    ({"release_duration_s": 4.0}, {}, (1.7, 2.3)),
    ({"timing": "dynamics"}, {}, (0.05, 0.5)),
    ({"timing": "dynamics"}, DEFAULT_LEVELS, (0.5, 1.5)),
], ids=["1 s release", "4 s release", "dynamics-timed", "dynamics-timed, default levels"])
def test_a_healthy_structure_off_the_model_deploys_without_an_alarm(tmp_path, spawn, ros_node, plant, predictor,
                                                                    time_scale):
    seen = observe(ros_node)
    config = system_config(tmp_path, {"structure_simulator": plant,
                                      "predictor": {"release_duration_s": 2.0, **predictor}})
    launcher = launch(spawn, config, tmp_path / "run")
    assert run_to_exit(ros_node, launcher) == 0, launcher.output()
    alarms = [r.summary for _, r in seen.reports if r.level in NOT_OK]
    assert not alarms, alarms[:3]
    assert seen.fires() == {actuator: 1 for actuator in ALL_ACTUATORS}
    learned = [r.time_scale for _, r in seen.reports if r.time_scale != 1.0]
    assert learned and time_scale[0] < learned[-1] < time_scale[1], learned[-1:]  # from release 1, in effect for 2


def test_a_stuck_hairpin_on_a_slow_structure_stops_the_deployment_before_set_2(tmp_path, spawn, ros_node):
    seen = observe(ros_node)
    config = system_config(tmp_path, {"structure_simulator": {"release_duration_s": 3.0,
                                                              "fault_stuck_hairpin": "set1_arm2"}})
    launcher = launch(spawn, config, tmp_path / "run")
    assert run_to_exit(ros_node, launcher) != 0
    assert not [c for _, c in seen.commands if c.set_id == "set2"], "set 2 was commanded"
    flagged = {(c.detector, c.arm) for _, r in seen.reports if r.level in NOT_OK for c in r.channels}
    assert ("symmetry", 2) in flagged and {arm for _, arm in flagged} == {2}, flagged
    assert "NOT DEPLOYED" in launcher.output()
