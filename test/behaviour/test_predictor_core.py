"""The predictor core without ROS: the step it follows, each arm's release instant, learning once
per release from the latches it sees, and what each tick's message carries (a configuration that
no longer changes computed once, then only restamped)."""
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from deploy_ros.kinematics.structure_file import load_structure
from deploy_ros.model.messages import ActuatorState, ActuatorStatus, SequencerState, Stage
from deploy_ros.model.sequence_state import SequenceStateView
from deploy_ros.model.structure import ARMS, LATCHED_PROGRESS, StructureSample
from deploy_ros.prediction.envelope import EnvelopeModel, EnvelopeSettings, crossing_time_s
from deploy_ros.prediction.path import AdmissiblePaths
from deploy_ros.prediction.predictor import KinematicPredictor, Lesson
from deploy_ros.prediction.timeline import DeploymentTimeline
from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated

SEQUENCE = load_validated(DEFAULT_SEQUENCE)
TIMELINE = DeploymentTimeline(load_structure()[0], SEQUENCE.steps, 2.0)
PATHS = AdmissiblePaths(TIMELINE)
UNCOIL, SET1, SET2, TENSION = range(4)
LATCH_S = crossing_time_s(TIMELINE.timing, 0, LATCHED_PROGRESS)
"""When the model's first release latches, s after it."""


def predictor(**settings) -> KinematicPredictor:
    return KinematicPredictor(TIMELINE, SEQUENCE.checksum, SEQUENCE.actuator_sets, TIMELINE.timing,
                              EnvelopeSettings(**settings))


def state(stamp_s, step_index, stage=Stage.COMMANDING, sequencer=SequencerState.RUNNING, checksum=None):
    return SequenceStateView(stamp_s, int(sequencer), int(stage), step_index, len(SEQUENCE.steps),
                             SEQUENCE.checksum if checksum is None else checksum)


def released(stamp_s, actuator):
    return ActuatorStatus(stamp_s, actuator, actuator.split("_")[0], ActuatorState.RELEASED, 1)


def release(core, step_index, at=100.0, arms=range(ARMS)):
    """The sequencer at `step_index` from 99.9, and the hairpins of `arms` of its set let go at `at`."""
    assert core.add_state(state(99.9, step_index), 99.9) is None
    set_id = SEQUENCE.steps[step_index].set_id
    for arm in arms:
        assert core.add_status(released(at, f"{set_id}_arm{arm}"), at) is None


def measured(stamp_s, step_index, tau):
    values = PATHS.step(step_index).at(np.broadcast_to(np.asarray(tau, dtype=float), (ARMS,)))
    return StructureSample(stamp_s, step_index, values, np.zeros(values.shape[1:], dtype=np.uint8))


# ------------------------------------------------------------------ the step and the release instants

def test_it_streams_the_sequencers_step_and_nothing_of_a_state_it_refuses():
    core = predictor()
    assert core.add_state(state(10.0, SET1), 10.0) is None
    assert core.tick(10.0).step_id == "release_set1"
    assert "not of" in core.add_state(state(11.0, SET2, checksum="sha256:other"), 11.0)
    assert "repeated or out of order" in core.add_state(state(9.0, SET2), 11.0)
    assert core.tick(11.0).step_id == "release_set1"
    assert core.add_state(state(12.0, TENSION, Stage.DONE, SequencerState.COMPLETE), 12.0) is None
    done, flat = core.tick(12.0), TIMELINE.progress(TENSION, None, complete=True)
    assert done.step_id == "tension" and (flat.full == 1.0).all()
    np.testing.assert_array_equal(done.sample.values, TIMELINE.sample(12.0, TENSION, flat.partial, flat.full).values)


def test_each_arm_is_clocked_from_its_hairpins_release_and_the_others_from_settling():
    core = predictor()
    release(core, SET1, at=100.0, arms=(0, 1))
    assert np.isnan(core.tick(100.5).envelope.release_stamps_s[2:]).all()
    assert core.add_state(state(100.6, SET1, Stage.SETTLING), 100.6) is None
    assert core.add_state(state(100.7, SET1, Stage.SETTLING), 100.7) is None  # the first SETTLING counts
    np.testing.assert_array_equal(core.tick(100.8).envelope.release_stamps_s, [100.0, 100.0, 100.6, 100.6])
    assert core.add_status(released(100.9, "set1_arm2"), 100.9) is None
    np.testing.assert_array_equal(core.tick(101.0).envelope.release_stamps_s, [100.0, 100.0, 100.9, 100.6])


def test_a_status_it_refuses_changes_nothing():
    core = predictor()
    release(core, SET1, arms=())
    assert "unknown actuator" in core.add_status(released(100.0, "set9_arm0"), 100.0)
    assert "in the future" in core.add_status(released(105.0, "set1_arm0"), 100.0)
    assert np.isnan(core.tick(100.0).envelope.release_stamps_s).all()


def test_a_new_step_restarts_the_release_clock():
    core = predictor()
    release(core, SET1)
    assert core.add_state(state(100.1, SET1, Stage.SETTLING), 100.1) is None
    assert core.add_state(state(103.0, SET2), 103.0) is None
    update = core.tick(103.0)
    assert update.step_id == "release_set2" and np.isnan(update.envelope.release_stamps_s).all()
    assert update.step_progress == 0.0  # set 2 held until its own hairpins let go


# ------------------------------------------------------------------ learning

def test_a_release_teaches_once_every_arm_is_seen_latched_and_rescales_what_follows():
    core = predictor()
    release(core, SET1)
    core.tick(100.0)
    assert core.learning
    assert core.add_measured(measured(99.95, SET1, 1.0)).learned is None  # before the release: not its latch
    assert core.add_measured(measured(100.0 + 1.2 * LATCH_S, SET1, [1.0, 1.0, 0.5, 0.5])).learned is None
    lesson = core.add_measured(measured(100.0 + 1.5 * LATCH_S, SET1, 1.0))
    assert lesson.refused is None and lesson.release_index == 0
    expected = EnvelopeModel(TIMELINE.timing, len(TIMELINE.scheme))
    expected.learn(0, np.array([1.2, 1.2, 1.5, 1.5]) * LATCH_S)
    assert lesson.learned.releases == 1 and lesson.learned.time_scale == pytest.approx(1.35)
    assert lesson.learned.arm_spread == pytest.approx(expected.learned.arm_spread)
    assert not core.learning and core.add_measured(measured(104.0, SET1, 1.0)) == Lesson()  # once per release
    assert core.tick(104.0).envelope.releases_learned == 1  # sent again: what was learned changed
    assert core.add_state(state(105.0, SET2), 105.0) is None
    envelope = core.tick(105.0).envelope
    assert envelope.predicted_latch_s == pytest.approx(expected.envelope(1, np.full(ARMS, np.nan)).predicted_latch_s)
    # the stream follows the learned time scale: half the scaled duration is half the step
    assert core.add_status(released(105.0, "set2_arm0"), 105.0) is None
    assert core.add_state(state(105.1, SET2, Stage.SETTLING), 105.1) is None
    duration = TIMELINE.timing.duration_s(1) * 1.35
    assert core.tick(105.1 + duration / 2).step_progress == pytest.approx(0.5)


def test_a_release_later_than_its_envelope_teaches_nothing():
    core = predictor(slowest=1.2)
    release(core, SET1)
    lesson = core.add_measured(measured(100.0 + 3 * LATCH_S, SET1, 1.0))
    assert lesson.refused.startswith("not learned from: release 1 latched") and lesson.learned is None
    assert core.tick(101.0).envelope.releases_learned == 0


def test_nothing_is_learned_outside_a_release_before_every_arm_let_go_or_with_learning_off():
    core = predictor()
    assert core.add_state(state(99.0, UNCOIL), 99.0) is None
    assert not core.learning
    release(core, SET1, arms=(0, 1, 2))
    assert not core.learning  # arm 3 neither released nor settling
    off = KinematicPredictor(TIMELINE, SEQUENCE.checksum, SEQUENCE.actuator_sets, TIMELINE.timing, learn=False)
    release(off, SET1)
    assert not off.learning and off.add_measured(measured(104.0, SET1, 1.0)) == Lesson()


# ------------------------------------------------------------------ what each tick carries

def test_a_held_configuration_is_computed_once_then_only_restamped():
    core = predictor()
    assert core.add_state(state(10.0, UNCOIL), 10.0) is None
    first = core.tick(10.0)
    assert first.sample is not None and first.envelope is not None and first.step_progress == 1.0
    assert [core.tick(t).sample for t in (10.02, 10.04)] == [None, None]
    assert core.tick(10.06).envelope is None


def test_a_release_is_computed_every_tick_until_every_arm_has_latched():
    core = predictor()
    release(core, SET1, at=100.0)
    moving = [core.tick(100.0 + t) for t in (0.5, 0.52, 0.54)]
    assert all(update.sample is not None for update in moving)
    assert moving[0].envelope is not None and moving[1].envelope is None
    assert [update.sample.stamp_s for update in moving] == [100.5, 100.52, 100.54]
    end = TIMELINE.timing.duration_s(0)
    assert core.tick(100.0 + end).sample is not None  # the latch itself
    assert core.tick(100.02 + end).sample is None
    assert core.add_status(released(100.1, "set1_arm0"), 100.1) is None  # a later report: the first counts
    assert core.tick(100.04 + end).sample is None


def test_the_envelope_is_sent_again_when_an_arm_lets_go():
    core = predictor()
    release(core, SET1, at=100.0, arms=(0,))
    assert core.tick(100.0).envelope is not None and core.tick(100.02).envelope is None
    assert core.add_status(released(100.03, "set1_arm1"), 100.03) is None
    assert core.tick(100.04).envelope.release_stamps_s[1] == 100.03


def test_the_model_names_the_releases_it_does_not_believe():
    first, second = TIMELINE.timing.predictions
    doubted = replace(second, pull=SimpleNamespace(valid=False, worst_ratio=3.0))
    timing = replace(TIMELINE.timing, predictions=(first, doubted))
    core = KinematicPredictor(TIMELINE.with_timing(timing), SEQUENCE.checksum, SEQUENCE.actuator_sets, timing)
    assert [doubt.split(":")[0] for doubt in core.doubts] == ["release 2"]
    assert "3.0 x" in core.doubts[0] and predictor().doubts == []
