"""The sequencer killed (SIGKILL) mid-deployment and restarted on the same journal, every node a real
process over real DDS.

1. Killed once set 1 is journaled released: the restarted sequencer resumes at the first incomplete
   step, and over both lives every hairpin gets exactly one FIRE, set 2 only after set 1 is out.
2. Killed while a FIRE's RELEASED acknowledgement is lost (`fault_lose_ack`): the restarted
   sequencer comes up in SAFE_HOLD naming that actuator and refuses to run; once the actuator
   reports RELEASED an operator resumes, the next run ARMs it again, it answers ALREADY_RELEASED,
   and it is never fired a second time.

`deploy-ros launch --nodes-only` starts the nodes; the test is flight software and operator (it
sends the goal, again after the restart) and its own node is the probe: it counts every command
on /deploy/release_command and every actuator ack and status over both sequencer lives,
independently of the sequencer. Every wait is on a condition (a DDS observation, a journal record,
a process's output) with a generous deadline: no fixed sleeps (this runs on 2 loaded cores).
The two lives are told apart by the messages' own stamps (the sequencer's clock, the system clock
of this one machine), not by when the probe took them: while the test waits for the kill, messages
of the first life can sit in the probe's queue and be taken after the restart.
"""
import json
import os
import signal
import time
from pathlib import Path

from system_harness import (
    ALL_ACTUATORS, FAST, alive, child_pid, first_answer, launch, observe, operator_requests, restart_node,
    set_parameters, stamp_s, system_config, until, wait_ready)

from deploy_ros.model import topics
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.sequencing import replay, write_sequence

NODES = ["sequencer", "coil_mechanism", "hairpin_set1=hairpin_actuator", "hairpin_set2=hairpin_actuator",
         "predictor", "structure_simulator", "monitor", "lifecycle_manager"]
SET1, SET2 = ALL_ACTUATORS[:4], ALL_ACTUATORS[4:]
# A goal to a freshly (re)started sequencer waits up to start_timeout_s for every node to be heard:
# DDS discovery of a new process on a loaded 2-core machine can take longer than the default 5 s.
# A monitor FATAL holds instead of aborting, and the test, as operator, resumes holds the monitor's
# verdict caused once it is OK again (`_Operator`; a loaded machine can make the monitor STALE for a
# moment). A FATAL must not come, though: a restarted sequencer starts only once the monitor judges
# the step it begins at (SequencerCore.start_problem), so the predictor cannot still be predicting
# the previous sequencer's step while the plant moves on (seen in ~1 run in 10 before that wait);
# the monitor judges no measurement against a prediction of a step the sequencer has left (StepGate:
# a predictor that hears the sequencer late, as on a loaded machine), and a moment without
# measurements is not a lag (the symmetry test judges what the samples prove: a 1 s gap in
# mid-release was FATAL under load before).
RESTARTABLE = {"sequencer": {"start_timeout_s": 20.0, "reaction_fatal": "hold"}}
ARM, FIRE = 1, 2  # ReleaseCommand actions (also ActuatorAck.action)
RELEASED, ALREADY_RELEASED = 1, 2  # ActuatorAck results


# ------------------------------------------------------------------ helpers

def _watch_actuators(ros_node):
    """The probe's view of the actuators: every ack and status, with the time it was taken."""
    from deploy_ros_msgs.msg import ActuatorAck, ActuatorStatus

    acks, statuses = [], []
    for message_type, topic, store in ((ActuatorAck, topics.ACTUATOR_ACK, acks),
                                       (ActuatorStatus, topics.ACTUATOR_STATUS, statuses)):
        ros_node.node.create_subscription(message_type, topic.name, lambda m, s=store: s.append((time.monotonic(), m)),
                                          topic_qos(topic))
    return acks, statuses


def _records(journal: Path) -> list[dict]:
    """The journal's complete records (a last line still being written is left out)."""
    return [json.loads(line) for line in journal.read_bytes().split(b"\n")[:-1]]


def _journal(ros_node, launcher, run_dir: Path) -> Path:
    """The sequencer's journal file, once it exists."""
    found = until(ros_node, launcher, lambda: sorted((run_dir / "journal").glob("*.jsonl")), 30, "the journal")
    assert len(found) == 1, found
    return found[0]


def _start(ros_node, launcher, seen, client, since: float):
    """Wait for a restarted sequencer's life, started after `since` (system time, s: a state stamped
    after it), its action server, and a monitor verdict OK on fresh measurements (the restarted
    sequencer starts only once the monitor judges its step); the first state that life reported."""
    from deploy_ros_msgs.msg import DivergenceReport

    def state():
        fresh = [s for _, s in seen.states if stamp_s(s.header.stamp) > since]
        return fresh[0] if fresh else None

    def monitor_ok():
        return seen.reports and seen.reports[-1][1].level == DivergenceReport.OK \
            and seen.reports[-1][1].measurement_age_s < FAST["sequencer"]["monitor_timeout_s"]
    until(ros_node, launcher, lambda: state() is not None and client.server_is_ready() and monitor_ok(), 60,
          "the sequencer's state and action server, and the monitor OK")
    return state()


def _send_goal(ros_node, launcher, client):
    requests = operator_requests(ros_node, launcher)
    handle = first_answer(ros_node, lambda: client.send_goal_async(requests.goal()), 40,
                          "the run_deployment goal")
    assert handle.accepted
    return handle


class _Operator:
    """The test as operator: resumes a HOLD that the monitor's verdict caused (WARN, FATAL, STALE)
    once the monitor reports OK again, at most once a second, like the soak's operator; any other
    hold stays. `wait` and `result` spin for a condition, acting meanwhile. `resumed`: the reasons
    of the holds it resumed."""

    def __init__(self, ros_node, launcher, seen):
        from deploy_ros_msgs.srv import OperatorCommand

        self._requests = operator_requests(ros_node, launcher)
        self._client = ros_node.node.create_client(OperatorCommand, topics.RESUME.name)
        self._ros_node, self._launcher, self._seen = ros_node, launcher, seen
        self._pending, self._reason, self._sent_at = None, "", -1e9
        self.resumed: list[str] = []

    def tick(self) -> None:
        from deploy_ros_msgs.msg import DivergenceReport, SequenceState

        if self._pending is not None:
            if self._pending.done():
                if self._pending.result().accepted:
                    self.resumed.append(self._reason)
                self._pending = None
            elif time.monotonic() - self._sent_at > 5.0:
                self._pending = None  # unanswered: asked again below
            return
        state, reports = self._seen.state(), self._seen.reports
        if (state is None or state.state != SequenceState.HOLD
                or not ("monitor" in state.reason or "measurement" in state.reason)
                or not reports or reports[-1][1].level != DivergenceReport.OK
                or time.monotonic() - self._sent_at < 1.0 or not self._client.service_is_ready()):
            return
        self._reason, self._sent_at = state.reason, time.monotonic()
        self._pending = self._client.call_async(self._requests.command("resume", "test operator: monitor OK again"))

    def wait(self, predicate, timeout: float, what: str):
        """`until` predicate() holds, resuming monitor holds meanwhile."""
        return until(self._ros_node, self._launcher, lambda: (self.tick(), predicate())[1], timeout,
                     f"{what} (monitor holds resumed: {self.resumed})")

    def result(self, handle, timeout: float):
        """The goal's result."""
        future = handle.get_result_async()
        self.wait(future.done, timeout, "the run_deployment result")
        return future.result().result


def _kill_sequencer(launcher, pid: int) -> None:
    """SIGKILL the sequencer process; return once the launcher has seen it die (so no two sequencers
    ever hold the journal)."""
    os.kill(pid, signal.SIGKILL)
    launcher.wait_for_output(rf"process sequencer \(pid {pid}\) exited with code -9", 30)
    assert not alive(pid)


def _brief(commands) -> list[tuple]:
    """Release commands as (action, actuator, command id), for assertion messages."""
    return [({1: "ARM", 2: "FIRE", 3: "DISARM"}.get(c.action, c.action), c.actuator_id, c.command_id)
            for c in commands]


def _released_at(acks, statuses) -> dict:
    """Each actuator's first report, seen by the probe, of its hairpin out (a RELEASED status, or a
    RELEASED or ALREADY_RELEASED ack): its stamp (the actuator's clock)."""
    from deploy_ros_msgs.msg import ActuatorStatus

    out = {}
    for stamp, actuator in sorted(
            [(stamp_s(m.stamp), m.actuator_id) for _, m in statuses if m.state == ActuatorStatus.RELEASED]
            + [(stamp_s(m.stamp), m.actuator_id) for _, m in acks if m.result in (RELEASED, ALREADY_RELEASED)]):
        out.setdefault(actuator, stamp)
    return out


def _second_life(seen, restarted_at: float) -> list:
    """The release commands the probe saw from the sequencer started at `restarted_at` (system time)."""
    return [c for _, c in seen.commands if stamp_s(c.stamp) > restarted_at]


def _check_lives(seen, acks, statuses, journal: Path, restarted_at: float):
    """What must hold over both sequencer lives, from the probe and the journal; the commands the
    probe saw from the second life."""
    commands = [c for _, c in seen.commands]  # in the order sent (one writer per life, in turn)
    fires = [c for c in commands if c.action == FIRE]
    # Every hairpin exactly one FIRE over both lives.
    assert seen.fires() == {a: 1 for a in ALL_ACTUATORS}, seen.fires()
    # Set 2 fired only after every hairpin of set 1 had reported itself out.
    released = _released_at(acks, statuses)
    for command in fires:
        if command.actuator_id in SET2:
            late = [a for a in SET1 if released.get(a, float("inf")) > stamp_s(command.stamp)]
            assert not late, f"FIRE to {command.actuator_id} before {late} reported released"
    # Each FIRE repeats the token of the last ARM to the same actuator before it, in the same life.
    for index, command in enumerate(commands):
        if command.action == FIRE:
            life = stamp_s(command.stamp) > restarted_at
            arms = [c for c in commands[:index] if c.action == ARM and c.actuator_id == command.actuator_id
                    and (stamp_s(c.stamp) > restarted_at) == life]
            assert arms and arms[-1].arm_token == command.arm_token, _brief([command])
    # Command ids never reused: they increase over both lives (an actuator refuses a replayed id).
    ids = [c.command_id for c in commands]
    assert ids == sorted(ids) and len(set(ids)) == len(ids), ids
    # The journal replays with every step, and holds every command seen on DDS, and no other FIRE.
    state = replay(journal)
    assert state.completed_steps == (0, 1, 2, 3) and state.complete, state
    assert state.released_sets == ("set1", "set2") and state.released_actuators == set(ALL_ACTUATORS), state
    assert state.fired_actuators == set(ALL_ACTUATORS) and not state.unconfirmed_fires, state
    records = _records(journal)
    assert [r["type"] for r in records].count("OPEN") == 2  # one per sequencer life
    assert records[-1]["type"] == "COMPLETE"
    sent = {r["command_id"]: r for r in records if r["type"].endswith("_SENT") and r["type"] != "COIL_SENT"}
    for command in commands:
        record = sent.get(command.command_id)
        assert record is not None and record["actuator_id"] == command.actuator_id, _brief([command])
        assert record["type"] == {1: "ARM_SENT", 2: "FIRE_SENT", 3: "DISARM_SENT"}[command.action], \
            (record, _brief([command]))
    fire_records = [r for r in records if r["type"] == "FIRE_SENT"]
    assert sorted(r["actuator_id"] for r in fire_records) == ALL_ACTUATORS
    assert {r["command_id"] for r in fire_records} == {c.command_id for c in fires}
    assert [r["set_id"] for r in records if r["type"] == "SET_RELEASED"] == ["set1", "set2"]
    return _second_life(seen, restarted_at)


def _slow_release_acks(sequence_path: Path, ack_timeout_s: float) -> None:
    """Rewrite the test's sequence (with its checksum) with a longer ack timeout on release steps."""
    import yaml

    mapping = yaml.safe_load(sequence_path.read_text())["sequence"]
    for step in mapping["steps"]:
        if step["kind"] == "release":
            step["ack_timeout_s"] = ack_timeout_s
    write_sequence(sequence_path, mapping)


# ------------------------------------------------------------------ tests

def _deploys_to_the_end(ros_node, launcher, operator, client, seen) -> None:
    """A goal sent now completes the deployment (both sets), with no monitor FATAL on the way."""
    from deploy_ros_msgs.msg import SequenceState

    result = operator.result(_send_goal(ros_node, launcher, client), 90)
    assert result.success and result.final_state == SequenceState.COMPLETE, (result, operator.resumed)
    assert list(result.released_sets) == ["set1", "set2"] and result.steps_completed == 4, result
    until(ros_node, launcher, lambda: seen.state().state == SequenceState.COMPLETE, 10, "state COMPLETE")
    print(f"monitor holds resumed: {operator.resumed}")
    assert not [reason for reason in operator.resumed if "FATAL" in reason], operator.resumed


def test_sequencer_killed_after_set1_resumes_from_its_journal_and_fires_every_hairpin_once_in_order(
        tmp_path, spawn, ros_node):
    from deploy_ros_msgs.action import RunDeployment
    from deploy_ros_msgs.msg import SequenceState
    from rclpy.action import ActionClient

    seen = observe(ros_node)
    acks, statuses = _watch_actuators(ros_node)
    client = ActionClient(ros_node.node, RunDeployment, topics.RUN_DEPLOYMENT.name)
    run_dir = tmp_path / "run"
    launcher = launch(spawn, system_config(tmp_path, RESTARTABLE, nodes=NODES), run_dir, "--nodes-only")
    operator = _Operator(ros_node, launcher, seen)
    first = child_pid(launcher, "sequencer")
    wait_ready(ros_node, launcher)  # the sequencer READY, every node reporting, the monitor's verdict
    _send_goal(ros_node, launcher, client)
    journal = _journal(ros_node, launcher, run_dir)

    # Kill it once set 1 is journaled released, before set 2 is fired (set 1's snap takes 2 s).
    operator.wait(lambda: any(r["type"] == "SET_RELEASED" and r["set_id"] == "set1" for r in _records(journal)),
                  60, "set 1 journaled released")
    _kill_sequencer(launcher, first)
    before = _records(journal)  # what the first life left: nothing can write it now
    assert not [r for r in before if r["type"] == "FIRE_SENT" and r["actuator_id"] in SET2], \
        "set 2 was fired before the kill: the kill came too late to test a resume"
    assert sorted(r["actuator_id"] for r in before if r["type"] == "FIRE_SENT") == SET1

    restarted_at = time.time()  # system time: the clock the sequencer stamps its messages with
    again = restart_node(spawn, run_dir, "sequencer")
    restored = _start(ros_node, launcher, seen, client, since=restarted_at)
    assert restored.state == SequenceState.READY, restored
    assert list(restored.released_sets) == ["set1"] and restored.step_id == "release_set1", restored
    again.wait_for_output(r"JOURNAL_RESTORED .*1 of 4 steps done, released sets: set1", 20)
    assert not _second_life(seen, restarted_at), \
        f"the restarted sequencer acted by itself: {_brief(_second_life(seen, restarted_at))}"

    # Flight software sends the goal again: it goes on from the journal and completes.
    _deploys_to_the_end(ros_node, launcher, operator, client, seen)

    second_life = _check_lives(seen, acks, statuses, journal, restarted_at)
    # Set 1, known released from the journal, is not even armed again; set 2 is armed and fired once.
    assert not [c for c in second_life if c.actuator_id in SET1], _brief(second_life)
    assert sorted(c.actuator_id for c in second_life if c.action == FIRE) == SET2


def test_fire_with_a_lost_release_ack_restarts_in_safe_hold_and_that_hairpin_is_not_fired_again(
        tmp_path, spawn, ros_node):
    from deploy_ros_msgs.action import RunDeployment
    from deploy_ros_msgs.msg import ActuatorStatus, SequenceState
    from deploy_ros_msgs.srv import OperatorCommand
    from rclpy.action import ActionClient

    victim = "set1_arm1"
    others = [a for a in SET1 if a != victim]
    seen = observe(ros_node)
    acks, statuses = _watch_actuators(ros_node)
    client = ActionClient(ros_node.node, RunDeployment, topics.RUN_DEPLOYMENT.name)
    run_dir = tmp_path / "run"
    # The victim's hairpin comes out 3 s after its FIRE, so that its acknowledgement can be made to
    # be lost after the ARM's was heard (fault_lose_ack loses every ack of an actuator); release
    # acks may take 5 s, so the sequencer is still waiting for it when it is killed.
    config = system_config(tmp_path, {**RESTARTABLE, "hairpin_set1": {"fault_late": victim, "fault_late_s": 3.0}},
                           nodes=NODES)
    _slow_release_acks(tmp_path / "sequence.yaml", 5.0)
    launcher = launch(spawn, config, run_dir, "--nodes-only")
    operator = _Operator(ros_node, launcher, seen)
    first = child_pid(launcher, "sequencer")
    wait_ready(ros_node, launcher)  # the sequencer READY, every node reporting, the monitor's verdict
    _send_goal(ros_node, launcher, client)
    journal = _journal(ros_node, launcher, run_dir)

    operator.wait(lambda: victim in seen.fires(), 60, f"the FIRE to {victim}")
    set_parameters(ros_node, "hairpin_set1", {"fault_lose_ack": victim})

    def fire_acked(records, actuator):
        fired = {r["command_id"] for r in records if r["type"] == "FIRE_SENT" and r["actuator_id"] == actuator}
        return any(r["type"] == "ACK" and r["command_id"] in fired and r["result"] == RELEASED for r in records)
    operator.wait(lambda: all(fire_acked(_records(journal), a) for a in others), 30,
                  f"the releases of {', '.join(others)} journaled")
    _kill_sequencer(launcher, first)
    before = _records(journal)
    (fire,) = [r for r in before if r["type"] == "FIRE_SENT" and r["actuator_id"] == victim]
    assert not [r for r in before if r["type"] == "ACK" and r["command_id"] == fire["command_id"]], \
        "the victim's FIRE was acknowledged before the kill"
    assert not [r for r in before if r["type"] in ("ABORT", "SET_RELEASED")], before[-5:]

    restarted_at = time.time()
    again = restart_node(spawn, run_dir, "sequencer")
    held = _start(ros_node, launcher, seen, client, since=restarted_at)
    assert held.state == SequenceState.SAFE_HOLD, held
    assert f"{victim} (command {fire['command_id']}, step 1)" in held.reason, held.reason
    assert not [a for a in ALL_ACTUATORS if a != victim and a in held.reason], held.reason
    again.wait_for_output(rf"SAFE_HOLD .*{victim}", 20)

    # It refuses to run from SAFE_HOLD, and sends nothing.
    refused = operator.result(_send_goal(ros_node, launcher, client), 20)
    assert not refused.success and "SAFE_HOLD" in refused.reason, refused
    assert seen.state().state == SequenceState.SAFE_HOLD
    assert not _second_life(seen, restarted_at), \
        f"release commands from SAFE_HOLD: {_brief(_second_life(seen, restarted_at))}"

    # The operator checks the actuator: its hairpin is out, though its acknowledgement never arrived.
    # Two RELEASED reports: the second comes a status period after the release, so an ack that was
    # not lost (published with the first) would have been seen by then.
    until(ros_node, launcher, lambda: sum(m.actuator_id == victim and m.state == ActuatorStatus.RELEASED
                                          for _, m in statuses) >= 2, 30, f"{victim} reporting RELEASED")
    assert not [m for _, m in acks if m.command_id == fire["command_id"]], "the lost ack was seen on DDS"
    set_parameters(ros_node, "hairpin_set1", {"fault_lose_ack": ""})  # the message loss is over
    resume = ros_node.node.create_client(OperatorCommand, topics.RESUME.name)
    requests = operator_requests(ros_node, launcher)
    response = first_answer(ros_node, lambda: resume.call_async(requests.command("resume", "checked: out")),
                            30, "/sequencer/resume")
    assert response.accepted and response.state == SequenceState.READY, response.message

    _deploys_to_the_end(ros_node, launcher, operator, client, seen)

    second_life = _check_lives(seen, acks, statuses, journal, restarted_at)
    # As designed: the next run ARMs the unacknowledged one (only it: the others are known released),
    # it answers ALREADY_RELEASED and does nothing, and it is counted released, never fired again.
    # (A DISARM to it would follow only a hold in the middle of that ARM round: answered alike.)
    to_set1 = [c for c in second_life if c.actuator_id in SET1]
    assert to_set1 and to_set1[0].action == ARM and {c.actuator_id for c in to_set1} == {victim} \
        and FIRE not in {c.action for c in to_set1}, _brief(second_life)
    ids = {c.command_id for c in to_set1}
    ros_node.spin_until(lambda: {m.command_id for _, m in acks} >= ids, 10, "the acks to those commands")
    assert {m.result for _, m in acks if m.command_id in ids} == {ALREADY_RELEASED}
    records = _records(journal)
    assert {r["result"] for r in records if r["type"] == "ACK" and r["command_id"] in ids} == {ALREADY_RELEASED}
    assert len([r for r in records if r["type"] == "ACK" and r["command_id"] in ids]) == len(ids)
    assert "RESUME" in [r["type"] for r in records if r["seq"] > fire["seq"]]
    assert "UNEXPECTED_RELEASE" not in seen.codes()
