"""Clock jumps with explicit times. Each node has two clocks (deploy_ros.model.timebase): a
steady one that never steps, which every timeout runs on, and its ROS clock, which stamps run on.
Here one node's ROS clock steps by an hour, back or forward, while its steady clock and the other
nodes' clocks run on. What must hold: nothing is fired on a stepped view, every timeout still
expires on the steady clock (not all at once, not an hour late), the monitor's verdict becomes
STALE rather than staying OK, and once the clocks agree again the deployment goes on, or resumes
from its journal, without any hairpin fired twice.

`Deployment` drives the sequencer core with the real mock actuator and coil cores (their command
gates included) and a stand-in monitor, each node on its own clocks, with instant delivery.
"""
import math
from collections import Counter

import numpy as np
import pytest

from deploy_ros.mock.coil import CoilConfig, CoilMechanismCore
from deploy_ros.mock.hairpin import HairpinActuatorCore, HairpinConfig
from deploy_ros.model.messages import (
    AckResult, ActuatorState, ActuatorStatus, CoilAction, CoilCommand, CoilStatus, DivergenceLevel, DivergenceReport,
    EventCode, ReleaseAction, ReleaseCommand, SequencerState)
from deploy_ros.model.structure import ARMS, ReleaseEnvelope, StructureSample
from deploy_ros.model.timebase import Now, readings
from deploy_ros.monitoring.alignment import ExpectedPoint
from deploy_ros.monitoring.monitor import DivergenceMonitor, MonitorConfig
from deploy_ros.security.auth import CommandGate
from deploy_ros.sequencing import Journal, SequencerCore
from deploy_ros.sequencing.liveness import LivenessWatch
from sequencing_harness import default_mapping, make_sequence, scratch  # noqa: F401 (scratch is a fixture)
from monitoring_harness import PATHS

HOUR = 3600.0
T0 = 1.7e9
"""ROS (system) time at steady time 0, so that stamps look like real ones."""
MONITOR_TIMEOUT_S = 1.0
ACK_TIMEOUT_S = 1.0  # release steps of the default sequence


class Clock:
    """One node's clocks: steady = t (the true time, never steps); ROS = T0 + t + offset."""

    def __init__(self):
        self.offset = 0.0

    def at(self, t: float) -> Now:
        return Now(steady=t, stamp=T0 + t + self.offset)


class Deployment:
    """SequencerCore + real HairpinActuatorCore x 8 and CoilMechanismCore + a monitor that says OK,
    settled once the step's hairpins are out. Everything is delivered at once; every `dt` each
    node ticks, the coil reports its state and the monitor its verdict."""

    def __init__(self, scratch, journal_name="journal.jsonl"):
        mapping = default_mapping()
        mapping["steps"][0]["rate_rad_s"] = 2.0  # a 3 s uncoil (with the short arm below)
        self.sequence = make_sequence(scratch, mapping)
        self.journal_path = scratch / journal_name
        self.clocks = {name: Clock() for name in ("sequencer", "actuators", "coil", "monitor")}
        self.t = 0.0
        self.actuators = {a: HairpinActuatorCore(HairpinConfig(a, set_id))
                          for set_id, members in self.sequence.actuator_sets.items() for a in members}
        self.coil = CoilMechanismCore(CoilConfig(arm_length_m=0.5))
        self.sent = []  # (t, command) every command the sequencer sent
        self.events = []  # (t, SequenceEvent) every event of the core
        self.refused_by_hardware = []  # (t, reason) commands an actuator or the coil refused
        self.monitor_on = True
        self.new_core()

    def new_core(self):
        """A sequencer (re)started over the journal (a restart after a crash)."""
        if getattr(self, "core", None) is not None:
            self.core._journal.close()
        journal = Journal.open(self.journal_path, self.sequence, self.now("sequencer").stamp)
        self.core = SequencerCore(self.sequence, journal, self.now("sequencer"), monitor_timeout_s=MONITOR_TIMEOUT_S)
        return self.core

    def now(self, node: str) -> Now:
        return self.clocks[node].at(self.t)

    def step_clock(self, node: str, seconds: float):
        """Step the ROS clock of `node` (a realistic NTP step: its steady clock does not move)."""
        self.clocks[node].offset += seconds

    def route(self, outputs):
        queue = [outputs]
        while queue:
            out = queue.pop(0)
            self.events += [(self.t, event) for event in out.events]
            for command in out.commands:
                self.sent.append((self.t, command))
                if isinstance(command, ReleaseCommand):
                    for ack in self.actuators[command.actuator_id].handle(command, self.now("actuators")):
                        if ack.result == AckResult.REJECTED:
                            self.refused_by_hardware.append((self.t, ack.reason))
                        queue.append(self.core.on_ack(ack, self.now("sequencer")))
                else:
                    reason = self.coil.handle(command, self.now("coil"))
                    if reason:
                        self.refused_by_hardware.append((self.t, reason))
        return outputs

    def report(self) -> DivergenceReport:
        step_index = self.core.snapshot(self.now("sequencer")).step_index
        step = self.sequence.steps[step_index]
        settled = step.kind == "release" and all(
            self.actuators[a].state is ActuatorState.RELEASED for a in self.sequence.actuator_sets[step.set_id])
        return DivergenceReport(stamp_s=self.now("monitor").stamp, level=int(DivergenceLevel.OK),
                                step_index=step_index, step_settled=settled, measurement_age_s=0.02)

    def start(self):
        self.route(self.core.on_monitor(self.report(), self.now("sequencer")))
        out = self.route(self.core.start(self.now("sequencer")))
        assert out.accepted, out.message

    def run(self, until: float, stop=lambda: False, dt: float = 0.05):
        """Advance to `until` (or until stop() after a step); the time reached."""
        while self.t < until - 1e-9:
            self.t = round(self.t + dt, 9)
            self.route(self.core.tick(self.now("sequencer")))
            for actuator in self.actuators.values():
                for ack in actuator.tick(self.now("actuators")):
                    self.route(self.core.on_ack(ack, self.now("sequencer")))
            self.route(self.core.on_coil_state(self.coil.step(self.now("coil")), self.now("sequencer")))
            if self.monitor_on:
                self.route(self.core.on_monitor(self.report(), self.now("sequencer")))
            if stop():
                break
        return self.t

    def state(self) -> SequencerState:
        return self.core.snapshot(self.now("sequencer")).state

    def reason(self) -> str:
        return self.core.snapshot(self.now("sequencer")).reason

    def commands(self, since=-math.inf, actions=(ReleaseAction.ARM, ReleaseAction.FIRE)):
        return [c for t, c in self.sent if t >= since and isinstance(c, ReleaseCommand) and c.action in actions]

    def fires(self) -> Counter:
        return Counter(c.actuator_id for c in self.commands(actions=(ReleaseAction.FIRE,)))

    def released(self) -> set:
        return {a for a, core in self.actuators.items() if core.state is ActuatorState.RELEASED}

    def first_event(self, code, since=-math.inf):
        return next(((t, e) for t, e in self.events if t >= since and e.code == code), (None, None))

    def rejections(self, since=-math.inf) -> list[str]:
        return [e.detail for t, e in self.events if t >= since and e.code == EventCode.INPUT_REJECTED]

    def finish(self, until: float = 60.0):
        return self.run(until, stop=lambda: self.state() in (SequencerState.COMPLETE, SequencerState.ABORTED))


ALL = [f"set{s}_arm{a}" for s in (1, 2) for a in range(4)]
SET1 = ALL[:4]


def test_the_bench_deploys_when_every_clock_agrees(scratch):
    d = Deployment(scratch)
    d.start()
    d.finish()
    assert d.state() is SequencerState.COMPLETE
    assert d.fires() == {a: 1 for a in ALL} and d.released() == set(ALL)
    assert not d.refused_by_hardware and not d.rejections()


@pytest.mark.parametrize("step", [-HOUR, +HOUR])
def test_sequencer_clock_step_during_the_uncoil_holds_on_the_monitor_timeout_then_goes_on(scratch, step):
    d = Deployment(scratch)
    d.start()
    d.run(1.0)
    assert d.state() is SequencerState.RUNNING and d.coil.step(d.now("coil")).state == CoilStatus.UNCOILING
    d.step_clock("sequencer", step)
    stepped = d.t

    # No deadline moves with the step: a forward hour expires none (the uncoil's settle timeout is 120 s).
    d.run(stepped + 0.5)
    assert d.state() is SequencerState.RUNNING
    # Every input now looks an hour away: refused, so the monitor falls silent: STALE, hold.
    assert all(("in the future" if step < 0 else "is stale") in r for r in d.rejections(since=stepped))
    d.run(stepped + MONITOR_TIMEOUT_S + 0.2, stop=lambda: d.state() is SequencerState.HOLD)
    held_at, _ = d.first_event(EventCode.HOLD, since=stepped)
    assert d.state() is SequencerState.HOLD and "monitor silent" in d.reason()
    assert stepped + MONITOR_TIMEOUT_S < held_at <= stepped + MONITOR_TIMEOUT_S + 0.1
    # The hold's STOP is stamped on the stepped clock: the coil refuses it (it finishes its
    # commanded uncoil and brakes by itself).
    stop = [c for t, c in d.sent if t >= stepped and isinstance(c, CoilCommand) and c.action == CoilAction.STOP]
    assert stop and abs(stop[0].stamp_s - (T0 + held_at) - step) < 1e-6
    assert any(("expired" if step < 0 else "in the future") in r for _, r in d.refused_by_hardware)

    d.run(stepped + 8.0)  # as long as the clock is wrong: held, nothing armed or fired
    assert d.state() is SequencerState.HOLD and not d.commands(since=stepped)
    assert not d.route(d.core.resume(d.now("sequencer"))).accepted

    d.step_clock("sequencer", -step)  # the clock is put right
    corrected = d.t
    d.run(corrected + 0.2)
    assert d.route(d.core.resume(d.now("sequencer"))).accepted
    d.finish()
    assert d.state() is SequencerState.COMPLETE
    assert d.fires() == {a: 1 for a in ALL} and d.released() == set(ALL)
    assert all(t > corrected for t, c in d.sent if isinstance(c, ReleaseCommand))


def test_sequencer_clock_step_back_while_firing_ends_in_the_ack_timeout_and_no_hairpin_fires_twice(scratch):
    d = Deployment(scratch)
    d.start()
    d.run(30.0, stop=lambda: bool(d.fires()))
    fired_at = d.t
    assert set(d.fires()) == set(SET1) and d.state() is SequencerState.RUNNING
    d.step_clock("sequencer", -HOUR)  # after the FIRE, before the hairpins are out (0.1 s latency)

    # The actuators release and say so, but their RELEASED acks look an hour ahead: refused.
    # The ack timeout runs on the steady clock: abort after 1 s, not after an hour.
    d.run(fired_at + 3.0, stop=lambda: d.state() is SequencerState.ABORTED)
    assert d.state() is SequencerState.ABORTED and "no acknowledgement within 1 s" in d.reason()
    assert fired_at + ACK_TIMEOUT_S < d.t <= fired_at + ACK_TIMEOUT_S + 0.1
    assert d.released() == set(SET1) and any("ack stamped" in r and "in the future" in r for r in d.rejections())

    # The clock is put right and the sequencer restarted over its journal: FIRE without an
    # acknowledgement is SAFE_HOLD; the operator resumes; set 1 answers ALREADY_RELEASED.
    d.step_clock("sequencer", +HOUR)
    d.run(d.t + 0.5)
    d.new_core()
    assert d.state() is SequencerState.SAFE_HOLD
    assert d.route(d.core.resume(d.now("sequencer"))).accepted and d.state() is SequencerState.READY
    d.start()
    d.finish()
    assert d.state() is SequencerState.COMPLETE
    assert d.fires() == {a: 1 for a in ALL} and d.released() == set(ALL)


@pytest.mark.parametrize("step, refused_as", [(-HOUR, "in the future"), (+HOUR, "expired")])
def test_actuator_clock_step_refuses_every_command_and_the_sequencer_holds_on_the_ack_timeout(
        scratch, step, refused_as):
    d = Deployment(scratch)
    d.start()
    d.run(1.0)
    d.step_clock("actuators", step)
    d.run(30.0, stop=lambda: bool(d.commands()))
    armed_at = d.t
    # Every ARM refused by the actuator's gate (the sequencer's stamp against its stepped clock);
    # its REJECTED acks, stamped on that clock, are refused by the sequencer in turn.
    assert len(d.refused_by_hardware) == 4 and all(refused_as in r for _, r in d.refused_by_hardware)
    assert any(("is stale" if step < 0 else "in the future") in r for r in d.rejections())
    d.run(armed_at + 2.0, stop=lambda: d.state() is SequencerState.HOLD)
    assert d.state() is SequencerState.HOLD and "no acknowledgement within 1 s" in d.reason()  # lost liveness
    assert armed_at + ACK_TIMEOUT_S < d.t <= armed_at + ACK_TIMEOUT_S + 0.1
    assert not d.fires() and not d.released()
    assert all(core.state is ActuatorState.SAFE for core in d.actuators.values())


@pytest.mark.parametrize("step", [-HOUR, +HOUR])
def test_monitor_clock_step_makes_its_reports_count_as_silence_and_nothing_is_armed(scratch, step):
    d = Deployment(scratch)
    d.start()
    d.run(1.0)
    d.step_clock("monitor", step)
    stepped = d.t
    d.run(20.0, stop=lambda: d.state() is SequencerState.HOLD)
    assert d.state() is SequencerState.HOLD and "monitor silent" in d.reason()
    assert d.t <= stepped + MONITOR_TIMEOUT_S + 0.1
    assert all("report" in r for r in d.rejections(since=stepped))
    d.run(d.t + 6.0)  # the uncoil ends meanwhile: nothing is armed while the monitor is not heard
    assert d.state() is SequencerState.HOLD and not d.commands()
    d.step_clock("monitor", -step)
    d.run(d.t + 0.2)
    assert d.route(d.core.resume(d.now("sequencer"))).accepted
    d.finish()
    assert d.state() is SequencerState.COMPLETE and d.fires() == {a: 1 for a in ALL}


# ------------------------------------------------------------------ liveness (actuator status)


def status(stamp_s, actuator="a0"):
    return ActuatorStatus(stamp_s, actuator, "set1", ActuatorState.SAFE, last_command_id=0)


@pytest.mark.parametrize("step, refused_as", [(-HOUR, "in the future"), (+HOUR, "stale")])
def test_liveness_counts_silence_on_the_steady_clock_when_the_sequencer_clock_steps(step, refused_as):
    watch, clock = LivenessWatch(timeout_s=2.0), Clock()
    t = 0.0
    while t < 5.0:  # a status every 0.5 s
        assert watch.check_status(status(T0 + t), None, clock.at(t)) is None
        watch.seen("a0", T0 + t, clock.at(t))
        t += 0.5
    clock.offset = step
    last_heard = t - 0.5
    while t < 10.0:  # the actuator goes on reporting, on its own (right) clock
        assert refused_as in watch.check_status(status(T0 + t), None, clock.at(t))
        assert (watch.silent(["a0"], clock.at(t)) == {}) == (t - last_heard <= 2.0), t
        t += 0.5
    assert watch.silent(["a0"], clock.at(10.0)) == {"a0": pytest.approx(10.0 - last_heard)}
    # By stamps alone (the old rule) a backward step would keep it looking alive for an hour, and
    # a forward one make it look lost at once.
    old_rule_age = clock.at(last_heard + 0.1).stamp - (T0 + last_heard)
    assert (old_rule_age < 0) if step < 0 else (old_rule_age > 2.0)


def test_a_late_status_counts_as_old_as_its_stamp_shows():
    watch = LivenessWatch(timeout_s=2.0)
    now = Now(steady=100.0, stamp=T0 + 100.0)
    watch.seen("a0", T0 + 98.5, now)  # transient_local history of an actuator that died 1.5 s ago
    assert watch.silent(["a0"], Now(100.4, T0 + 100.4)) == {}
    assert watch.silent(["a0"], Now(100.6, T0 + 100.6)) == {"a0": pytest.approx(2.1)}


# ------------------------------------------------------------------------------- the monitor


def sample(stamp):
    """The folded star of the uncoil step, as the sensors see it."""
    return StructureSample(stamp, 0, PATHS.step(0).values[0][:, None, :].repeat(ARMS, 1), np.zeros((ARMS, 3)))


def feed(monitor, clock, start, end, period=0.02):
    """Stream points and measured samples stamped on the senders' (right) clocks; the reasons of refusals."""
    reasons, t = [], start
    while t <= end + 1e-9:
        reasons.append(monitor.add_expected(ExpectedPoint(T0 + t, 0, 1.0, ReleaseEnvelope.none()), clock.at(t)))
        reasons.append(monitor.add_measured(sample(T0 + t - 0.01), clock.at(t)))
        t += period
    return [r for r in reasons if r]


@pytest.mark.parametrize("step", [-HOUR, +HOUR])
def test_monitor_verdict_goes_stale_not_ok_when_its_clock_steps(step):
    config = MonitorConfig(detectors=("threshold",), stale_timeout_s=0.5)
    monitor, clock = DivergenceMonitor(PATHS, config), Clock()
    assert not feed(monitor, clock, 0.0, 2.0)
    assert monitor.verdict(clock.at(2.0)).level == DivergenceLevel.OK
    clock.offset = step
    reasons = feed(monitor, clock, 2.02, 4.0)
    verdict = monitor.verdict(clock.at(4.0))
    assert verdict.level == DivergenceLevel.STALE and not verdict.step_settled and not verdict.channels
    assert verdict.stamp_s == pytest.approx(T0 + 4.0 + step)
    if step < 0:
        # Stepped back: every sample looks an hour ahead and is refused; STALE once nothing has
        # arrived for stale_timeout_s on the steady clock...
        assert reasons and all("in the future" in r for r in reasons)
        assert monitor.verdict(clock.at(2.4)).level == DivergenceLevel.OK
        assert monitor.verdict(clock.at(2.6)).level == DivergenceLevel.STALE
        assert "arrived" in verdict.summary and verdict.measurement_age_s == pytest.approx(2.0)  # since it arrived
        # ...where by stamps alone the newest sample would look ever younger: OK for an hour.
        assert monitor.verdict(Now(steady=2.0, stamp=T0 + 4.0 + step)).level == DivergenceLevel.OK
    else:
        # Stepped forward: samples are taken but an hour old: STALE at once.
        assert not reasons and "s old" in verdict.summary
        assert verdict.measurement_age_s == pytest.approx(HOUR + 0.01)
    clock.offset = 0.0  # put right: OK again as soon as samples are judged
    assert not feed(monitor, clock, 4.02, 4.2)
    assert monitor.verdict(clock.at(4.2)).level == DivergenceLevel.OK


def test_a_stepped_monitor_verdict_is_refused_by_the_sequencer(scratch):
    d = Deployment(scratch)
    d.start()
    for step, reason in ((-HOUR, "is stale"), (+HOUR, "in the future")):
        d.run(d.t + 0.1)
        report = DivergenceReport(stamp_s=d.now("monitor").stamp + step, level=int(DivergenceLevel.OK),
                                  step_index=0, step_settled=False, measurement_age_s=0.0)
        out = d.core.on_monitor(report, d.now("sequencer"))
        assert not out.accepted and reason in out.message


# -------------------------------------------------------------- the actuator and the coil


def command(action, stamp, command_id, token=7, lifetime=1.0):
    return ReleaseCommand(stamp_s=stamp, expires_s=stamp + lifetime, actuator_id="a0", set_id="set1",
                          step_index=1, action=action, command_id=command_id, arm_token=token)


@pytest.mark.parametrize("step, refused_as", [(-HOUR, "in the future"), (+HOUR, "expired")])
def test_actuator_clock_step_refuses_commands_while_its_arm_window_and_release_run_on(step, refused_as):
    gate = CommandGate()
    assert gate.check(command(ReleaseAction.FIRE, T0, 1), b"", T0 + 0.5) is None
    assert refused_as in gate.check(command(ReleaseAction.FIRE, T0, 1), b"", T0 + 0.5 + step)

    actuator, clock = HairpinActuatorCore(HairpinConfig("a0", "set1", arm_window_s=2.0)), Clock()
    [ack] = actuator.handle(command(ReleaseAction.ARM, T0, 1), clock.at(0.0))
    assert ack.result == AckResult.ACCEPTED and actuator.state is ActuatorState.ARMED
    clock.offset = step
    [ack] = actuator.handle(command(ReleaseAction.FIRE, T0 + 0.5, 2), clock.at(0.5))
    assert ack.result == AckResult.REJECTED and refused_as in ack.reason and ack.stamp_s == T0 + 0.5 + step
    actuator.tick(clock.at(1.9))
    assert actuator.state is ActuatorState.ARMED
    actuator.tick(clock.at(2.1))  # the ARM lapses on the steady clock, not an hour early or late
    assert actuator.state is ActuatorState.SAFE
    assert actuator.status(clock.at(2.1)).stamp_s == T0 + 2.1 + step

    # A FIRE in progress completes after its latency, whatever the clock does meanwhile.
    actuator, clock = HairpinActuatorCore(HairpinConfig("a0", "set1", release_latency_s=0.1)), Clock()
    actuator.handle(command(ReleaseAction.ARM, T0, 1), clock.at(0.0))
    assert actuator.handle(command(ReleaseAction.FIRE, T0 + 0.01, 2), clock.at(0.01)) == []
    clock.offset = step
    assert actuator.tick(clock.at(0.1)) == []
    [released] = actuator.tick(clock.at(0.12))
    assert released.result == AckResult.RELEASED and released.stamp_s == T0 + 0.12 + step


def test_coil_clock_step_moves_the_drum_by_elapsed_steady_time_only():
    coil, clock = CoilMechanismCore(CoilConfig()), Clock()
    uncoil = CoilCommand(stamp_s=T0, expires_s=T0 + 2.0, command_id=1, step_index=0, action=CoilAction.UNCOIL,
                         rate_rad_s=1.0, target_extension=1.0)
    assert coil.handle(uncoil, clock.at(0.0)) is None
    before = coil.step(clock.at(1.0)).drum_angle_rad
    clock.offset = HOUR
    state = coil.step(clock.at(1.05))
    assert state.state == CoilStatus.UNCOILING and state.drum_angle_rad - before < 0.06
    assert state.stamp_s == pytest.approx(T0 + 1.05 + HOUR)


# ---------------------------------------------------------------- the core's time contract


def test_the_core_needs_a_steady_clock_but_not_a_monotonic_ros_clock(scratch):
    d = Deployment(scratch)
    out = d.core.tick(Now(steady=0.1, stamp=T0 - HOUR))
    assert out.accepted
    out = d.core.tick(Now(steady=0.05, stamp=T0 + 0.2))
    assert not out.accepted and "steady" in out.message
    assert readings(2.5) == (2.5, 2.5) and readings(Now(1.0, 2.0)) == (1.0, 2.0)


def test_node_clock_uses_the_steady_clock_unless_on_sim_time(ros_node):
    import rclpy
    from rclpy.clock import ClockType
    from rclpy.parameter import Parameter
    from rclpy.time import Time

    from deploy_ros.nodes.common import NodeClock

    clock = NodeClock(ros_node.node)
    assert not clock.sim_time and clock.create_timer(1.0, lambda: None).clock.clock_type == ClockType.STEADY_TIME
    sim = rclpy.create_node("clock_jump_sim", context=ros_node.context,
                            parameter_overrides=[Parameter("use_sim_time", value=True)])
    try:
        clock = NodeClock(sim)
        assert clock.sim_time and clock.create_timer(1.0, lambda: None).clock is sim.get_clock()
        sim.get_clock().set_ros_time_override(Time(seconds=50))  # what /clock does
        assert clock.stamp() == clock.steady() == 50.0
        sim.get_clock().set_ros_time_override(Time(seconds=20))  # a simulator reset: held
        assert clock.stamp() == 20.0 and clock.steady() == 50.0
    finally:
        sim.destroy_node()
