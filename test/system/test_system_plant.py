"""The monitor against structures that are not the model, over real DDS (`deploy-ros launch`): a
structure twice as fast or twice as slow as the predictor's 2 s release, or timed by its own
dynamics, deploys with no WARN or FATAL, and the predictor learns its time scale, also at the
levels the scene table gives it by default; a stuck hairpin of set 1 on a structure 1.5 times
slower than predicted still stops the deployment before set 2 is fired; and a structure whose
own geometry jams release 1 (square 1 against square 2's folded wall) is flagged on square 1 and
set 2 is never commanded."""
import pytest
import yaml

from system_harness import ALL_ACTUATORS, ROOT, launch, observe, run_to_exit, system_config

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


def test_a_structure_that_jams_in_release_1_is_flagged_on_square_1_and_set_2_never_fires(tmp_path, spawn, ros_node):
    """The flight side runs the default structure; the simulated one is built otherwise
    (config/plant_1p7m_jams_release1.yaml): its star passes, release 1 stops short of flat."""
    from deploy_ros_msgs.msg import ReleaseCommand, SequenceState

    seen = observe(ros_node)
    config = system_config(tmp_path, {"structure_simulator": {
        "plant_structure_file": str(ROOT / "config" / "plant_1p7m_jams_release1.yaml")}})
    policy = yaml.safe_load(config.read_text())["sequencer"]["ros__parameters"]
    assert (policy["reaction_warn"], policy["reaction_fatal"]) == ("hold", "abort")  # the default policy
    launcher = launch(spawn, config, tmp_path / "run")
    assert run_to_exit(ros_node, launcher) == 1, launcher.output()

    fired_at = min(t for t, c in seen.commands if c.action == ReleaseCommand.FIRE)
    assert not [r for t, r in seen.reports if t < fired_at and r.level in NOT_OK]  # the star and the uncoil pass
    alarms = [r for t, r in seen.reports if t > fired_at and r.level in NOT_OK]
    flagged = {(c.arm, c.square) for r in alarms for c in r.channels if c.level in NOT_OK}
    assert flagged == {(arm, 1) for arm in range(4)}, flagged  # square 1, on every arm
    held = [i for i, (_, s) in enumerate(seen.states) if s.state == SequenceState.HOLD and "monitor WARN" in s.reason]
    final = seen.state()  # WARN held the sequence, then FATAL aborted it
    assert held and final.state == SequenceState.ABORTED and "monitor FATAL" in final.reason, final
    assert seen.states[held[0]][1].step_id == final.step_id == "release_set1"
    assert list(final.released_sets) == ["set1"]
    assert not [c for _, c in seen.commands if c.set_id == "set2"], "set 2 was commanded (armed or fired)"
    assert seen.fires() == {actuator: 1 for actuator in ALL_ACTUATORS[:4]}  # set 1 once each
    assert "NOT DEPLOYED" in launcher.output()
