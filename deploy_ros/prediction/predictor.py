"""The kinematic predictor's core: which step the sequence is in, when each arm of its release let
go, what the releases seen teach about the next, and the expected configuration at each tick.

Pure: time is passed in, as stamps (s, the predictor's ROS clock): the prediction is matched with
measurements by stamp, from release instants that are stamps. Each input is checked, then applied:
it returns why it was refused, changing nothing, or None. `tick(now)` returns what the stream's
message at `now` carries that the last one did not: a configuration that no longer changes (a
held step, or a release with every arm latched) is computed once and only restamped after.

Each arm's clock in a release step starts at the stamp of its hairpin's RELEASED status (the
instant the structure starts to move), or, for an arm whose status has not arrived, when the
step's stage becomes SETTLING (every hairpin acknowledged released); the fold progress then
follows the timeline's timing profile. Once every arm of a release is seen latched in the
measured configurations, the release's time scale rescales the prediction and the envelope of
the releases after it (EnvelopeModel); each release teaches once.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .envelope import EnvelopeModel, EnvelopeSettings, Learned, ReleaseObserver, ScaledTiming
from .path import AdmissiblePaths
from .stream import PredictionStream
from .timeline import DeploymentTimeline
from ..model.messages import ActuatorStatus, SequencerState, Stage
from ..model.sequence_state import SequenceStateFilter, SequenceStateView
from ..model.structure import ARMS, SENSOR_BIAS_SPEC, SENSOR_NOISE_SPEC, ReleaseEnvelope, StructureSample
from ..sequencing.liveness import ReleaseInstants

SENSOR_SCALE = np.hypot(SENSOR_NOISE_SPEC, SENSOR_BIAS_SPEC)
"""How the latch observer weighs the channels of a measurement: their spread within spec."""


@dataclass(frozen=True)
class StreamUpdate:
    """What the stream's message at one tick carries that the previous tick's did not: `step_id`
    (the step it is about, "" past the last); `sample` and `step_progress`, the expected
    configuration (None: unchanged); `envelope`, the release envelope (None: unchanged)."""

    step_id: str
    sample: StructureSample | None
    step_progress: float
    envelope: ReleaseEnvelope | None


@dataclass(frozen=True)
class Lesson:
    """What one measured configuration taught: why it could not be learned from (`refused`), or
    the release it showed latched and what the releases seen now teach; all None: nothing yet."""

    refused: str | None = None
    release_index: int | None = None
    learned: Learned | None = None


class KinematicPredictor:
    """Feed `add_state`, `add_status` and (while `learning`) `add_measured` as they arrive; take
    `tick(now)` at the stream's rate."""

    def __init__(self, timeline: DeploymentTimeline, sequence_checksum: str,
                 actuator_sets: Mapping[str, Sequence[str]], envelope_timing,
                 settings: EnvelopeSettings = EnvelopeSettings(), learn: bool = True):
        """`timeline`: the sequence (of `sequence_checksum`, hairpin sets `actuator_sets`) at the
        stream's timing level; `envelope_timing`: the timing profile the envelope is drawn
        around; `learn`: rescale the next releases by the releases seen."""
        self.timeline = timeline
        self._model_timing = timeline.timing
        self._actuator_sets = actuator_sets
        self._envelopes = EnvelopeModel(envelope_timing, len(timeline.scheme), settings)
        self._learn = learn
        self._paths = AdmissiblePaths(timeline)
        self._observer = ReleaseObserver(SENSOR_SCALE)
        self._states = SequenceStateFilter(sequence_checksum)
        self._releases = ReleaseInstants(actuator_sets)
        self._stream = PredictionStream(timeline)
        self._step_index = 0
        self._settling_at: float | None = None  # when the step's stage became SETTLING
        self._complete = False
        self._enveloped = None  # what the envelope last returned was computed from
        self._filled = None  # what the configuration last returned was computed from
        self._latched = None  # what a configuration that no longer changes depends on: only restamped

    @property
    def doubts(self) -> list[str]:
        """The releases whose timing the model itself does not believe (the retractor's pull
        invalidates the path it assumes), one line each."""
        return [f"release {release + 1}: the retractor's pull invalidates the path the model assumes "
                f"({prediction.pull.worst_ratio:.1f} x the longerons' peak fold moment): its timing is not a prediction"
                for release, prediction in enumerate(getattr(self._model_timing, "predictions", ()))
                if not prediction.credible]

    def add_state(self, view: SequenceStateView, now: float) -> str | None:
        """A state of the sequencer: its step (a new step restarts the release clock and the latch
        observation), whether every hairpin is acknowledged released (SETTLING), whether it is done."""
        reason = self._states.admit(view, now)
        if reason is not None:
            return reason
        if view.step_index != self._step_index:
            self._step_index = view.step_index
            self._settling_at = None
            self._observer.reset()
        if view.stage == Stage.SETTLING and self._settling_at is None:
            self._settling_at = now
        self._complete = view.state == SequencerState.COMPLETE
        return None

    def add_status(self, status: ActuatorStatus, now: float) -> str | None:
        """An actuator's status: the first RELEASED report of a hairpin is when its arm let go."""
        reason, _ = self._releases.update(status, now)
        return reason

    @property
    def learning(self) -> bool:
        """Whether a measured configuration can teach anything now: learning is on, the step is a
        release with every arm released, and its latch has not been seen yet."""
        released = self._arm_release_times()
        return self._learn and released is not None and bool(np.isfinite(released).all()) and not self._observer.done

    def add_measured(self, sample: StructureSample) -> Lesson:
        """A measured configuration, of the current release once every arm has let go: once every
        arm is seen latched, that release's time scale rescales the prediction of the next."""
        if not self.learning:
            return Lesson()
        released = self._arm_release_times()
        if sample.stamp_s < released.max():
            return Lesson()
        latched = self._observer.observe(self._paths.step(self._step_index), sample.stamp_s, sample.values)
        if latched is None:
            return Lesson()
        release = self.timeline.release_of_step[self._step_index]
        try:
            learned = self._envelopes.learn(release, latched - released)
        except ValueError as error:
            return Lesson(refused=f"not learned from: {error}")
        self.timeline = self.timeline.with_timing(ScaledTiming(self._model_timing, learned.time_scale))
        self._latched = None
        return Lesson(release_index=release, learned=learned)

    def tick(self, now: float) -> StreamUpdate:
        """What the stream's message at `now` carries that the last one did not."""
        step_index, complete, released = self._step_index, self._complete, self._arm_release_times()
        released_key = None if released is None else released.tobytes()
        release = None if complete else self.timeline.release_of_step.get(step_index)
        envelope = None
        enveloped = (step_index, release, released_key, self._envelopes.learned)
        if enveloped != self._enveloped:  # the envelope changes only with these: not every tick
            envelope = self._envelopes.envelope(release, np.full(ARMS, np.nan) if released is None else released)
            self._enveloped = enveloped
        sample, step_progress = None, float("nan")
        # What the configuration depends on: a held step's is fixed; a release's moves with time
        # from its arms' release instants until every arm has latched (tau = 1), then is fixed.
        depends_on = (step_index, complete, released_key)
        if depends_on != self._latched:
            progress = self.timeline.progress(step_index, None if released is None else now - released,
                                              complete=complete)
            filled = (depends_on, None if progress.tau is None else progress.tau.tobytes())
            if filled != self._filled:  # also unchanged while no arm has released (tau = 0)
                sample, step_progress = self._stream.sample(now, step_index, progress), progress.step_progress
                self._filled = filled
            if progress.tau is None or np.all(progress.tau >= 1.0):
                self._latched = depends_on
        steps = self.timeline.steps
        return StreamUpdate(steps[step_index].id if step_index < len(steps) else "", sample, step_progress, envelope)

    def _arm_release_times(self) -> np.ndarray | None:
        """Per arm, when the current release step's hairpin let go (NaN: not yet); None outside a release step."""
        steps = self.timeline.steps
        step = steps[self._step_index] if self._step_index < len(steps) else None
        if step is None or step.kind != "release":
            return None
        fallback = np.nan if self._settling_at is None else self._settling_at
        instants = (self._releases.instant(actuator) for actuator in self._actuator_sets[step.set_id])
        return np.array([fallback if t is None else t for t in instants])
