"""Hairpin actuator node: one or several mock hairpin release actuators (HairpinActuatorCore)."""
from __future__ import annotations

from deploy_ros_msgs.msg import ActuatorAck, ActuatorStatus, ReleaseCommand
from rcl_interfaces.msg import SetParametersResult

from deploy_ros.mock.hairpin import DEFAULT_ACTUATORS, HairpinActuatorCore, HairpinConfig, HairpinFaults
from deploy_ros.model import topics
from deploy_ros.model.messages import AckResult, ActuatorState
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.common import (
    InputRejections, ManagedNode, NodeClock, Parameter, declare, declare_key_dir, finite_positive, load_keystore,
    state_file, string_list, value)
from deploy_ros.nodes.node_main import run_node
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.nodes.signing import SignedPublisher
from deploy_ros.security.auth import MAX_COMMAND_LIFETIME_S, ForgedCommand
from deploy_ros.security.keys import SEQUENCER

NACK_RESULTS = {"FAILED": AckResult.FAILED, "REJECTED": AckResult.REJECTED}
CORE_FAULTS = ("fault_stuck", "fault_late", "fault_late_s", "fault_nack", "fault_nack_result")
FAULT_PARAMETERS = CORE_FAULTS + ("fault_lose_ack",)


def hosted_ids(parameter: str, value: str, actuator_ids) -> set[str]:
    """The ids of a comma-separated id parameter; ValueError naming it for an id not hosted here."""
    ids = string_list(value)
    unknown = [i for i in ids if i not in set(actuator_ids)]
    if unknown:
        raise ValueError(f"parameter {parameter}: {', '.join(unknown)} not hosted by this node "
                         f"(actuator_ids: {', '.join(actuator_ids)})")
    return set(ids)


def faults_by_actuator(actuator_ids, stuck: str, late: str, late_s: float, nack: str,
                       nack_result: str) -> dict[str, HairpinFaults]:
    """Each hosted actuator's HairpinFaults from the fault parameters (comma-separated ids);
    ValueError naming the parameter for an id not hosted here or a bad value."""
    lists = {name: hosted_ids(name, value, actuator_ids)
             for name, value in (("fault_stuck", stuck), ("fault_late", late), ("fault_nack", nack))}
    finite_positive("fault_late_s", late_s, allow_zero=True)
    if nack_result not in NACK_RESULTS:
        raise ValueError(f"parameter fault_nack_result = {nack_result!r} must be one of {', '.join(NACK_RESULTS)}")
    return {actuator: HairpinFaults(
        stuck=actuator in lists["fault_stuck"],
        late_s=float(late_s) if actuator in lists["fault_late"] else 0.0,
        nack=NACK_RESULTS[nack_result] if actuator in lists["fault_nack"] else None)
        for actuator in actuator_ids}


class HairpinActuatorNode(ManagedNode):
    """Mock hairpin release actuators: release only on a valid ARM then FIRE (same arm_token,
    inside the arm window, authenticated when a key is set), after a latency.

    Subscribes:
        /deploy/release_command (deploy_ros_msgs/ReleaseCommand): commands for the hosted ids
            (others ignored: the topic is shared by every actuator node).
    Publishes:
        /deploy/actuator_ack (deploy_ros_msgs/ActuatorAck, signed): one per command for a hosted id
            that the sequencer signed, and RELEASED when a fired hairpin is out; a forged command
            gets no ack (it would speak for the sequencer's command of that id).
        /deploy/actuator_status (deploy_ros_msgs/ActuatorStatus, signed): per actuator, status_rate_hz
            and on every change.
        /deploy/input_rejections (deploy_ros_msgs/InputRejection): every command refused.
    Logs every state change of a hosted actuator (ARMED, FIRING, RELEASED, SAFE) with its last
    command id: the controller's own record of what it did and when.
    Parameters:
        actuator_ids (string[], the 8 ids of config/sequence_default.yaml): actuators hosted.
        set_ids (string[], set<k> of each id "set<k>_arm<a>"): hairpin set of each actuator,
            same length as actuator_ids.
        arm_window_s (double, 2.0): how long an ARM stays valid.
        release_latency_s (double, 0.1): FIRE to hairpin out (mock driver latency).
        future_tolerance_s (double, 0.5): how far ahead of this clock a command stamp may be.
        max_command_lifetime_s (double, 30.0): longest expires - stamp a command may claim.
        key_dir (string, ""): keystore: commands must carry the sequencer's signature, acks and
            statuses are signed by each hosted actuator id; "" = authentication off.
        state_dir (string, ""): directory of the state files <actuator id>.json that carry the
            released state and the command counter over a restart; "" = not kept (a restarted
            actuator forgets both: a warning says so).
        status_rate_hz (double, 2.0); tick_rate_hz (double, 50.0): release latency resolution.
        Time (NodeClock): the ARM window, the release latency and both timers on the steady
        clock; command expiry and future stamps, and every stamp sent, on the ROS clock.
        Faults, also settable at run time (take effect at the next FIRE):
        fault_stuck (string, ""): comma-separated ids that accept FIRE and never release.
        fault_late (string, ""): ids whose release takes fault_late_s longer.
        fault_late_s (double, 1.0).
        fault_nack (string, ""): ids that answer FIRE with fault_nack_result.
        fault_nack_result (string, "FAILED"): FAILED (actuator goes to FAULT) or REJECTED.
        fault_lose_ack (string, ""): ids whose acknowledgements are lost on the way (message
            loss: the actuator acts, the sequencer never hears of it).
    """

    def __init__(self):
        super().__init__("hairpin_actuator")
        self._time = NodeClock(self)
        declare(self, "actuator_ids", DEFAULT_ACTUATORS, "actuators hosted by this node")
        declare(self, "set_ids", Parameter.Type.STRING_ARRAY,
                "hairpin set of each actuator (default: set<k> of set<k>_arm<a>)")
        declare(self, "arm_window_s", 2.0, "ARM validity, s")
        declare(self, "release_latency_s", 0.1, "FIRE to hairpin out, s")
        declare(self, "future_tolerance_s", 0.5, "command stamp ahead of this clock allowed, s")
        declare(self, "max_command_lifetime_s", MAX_COMMAND_LIFETIME_S, "longest expires - stamp of a command, s")
        declare_key_dir(self)
        declare(self, "state_dir", "", "directory of the actuators' state files; empty = not kept", read_only=True)
        declare(self, "status_rate_hz", 2.0, "status rate, Hz")
        declare(self, "tick_rate_hz", 50.0, "core tick rate, Hz")
        for name, default, text in (
                ("fault_stuck", "", "comma-separated ids: FIRE accepted, never released"),
                ("fault_late", "", "comma-separated ids released fault_late_s late"),
                ("fault_late_s", 1.0, "extra release latency of fault_late ids, s"),
                ("fault_nack", "", "comma-separated ids answering FIRE with a NACK"),
                ("fault_nack_result", "FAILED", "FAILED or REJECTED"),
                ("fault_lose_ack", "", "comma-separated ids whose acks are lost")):
            declare(self, name, default, text)

    def configure(self) -> None:
        ids = string_list(value(self, "actuator_ids"))
        sets = value(self, "set_ids")
        sets = string_list(sets) if sets is not None else [i.split("_arm")[0] for i in ids]
        if not ids:
            raise ValueError("parameter actuator_ids is empty: this node would host no actuator")
        if len(set(ids)) != len(ids):
            raise ValueError(f"parameter actuator_ids lists an id twice: {ids}")
        if len(sets) != len(ids):
            raise ValueError(f"parameter set_ids has {len(sets)} entries for {len(ids)} actuator_ids")
        window = finite_positive("arm_window_s", value(self, "arm_window_s"))
        latency = finite_positive("release_latency_s", value(self, "release_latency_s"), allow_zero=True)
        future = finite_positive("future_tolerance_s", value(self, "future_tolerance_s"), allow_zero=True)
        lifetime = finite_positive("max_command_lifetime_s", value(self, "max_command_lifetime_s"))
        keystore = load_keystore(self, tuple(ids))
        key = keystore and keystore.public_key(SEQUENCER)
        state_dir = value(self, "state_dir")
        status_rate = finite_positive("status_rate_hz", value(self, "status_rate_hz"))
        tick_rate = finite_positive("tick_rate_hz", value(self, "tick_rate_hz"))
        fault_values = {name: value(self, name) for name in FAULT_PARAMETERS}
        faults = faults_by_actuator(ids, **{name.removeprefix("fault_"): fault_values[name] for name in CORE_FAULTS})
        self._acks_lost = hosted_ids("fault_lose_ack", fault_values["fault_lose_ack"], ids)
        self._fault_values = fault_values
        self._cores = {i: HairpinActuatorCore(HairpinConfig(i, s, window, latency, future, lifetime), key, faults[i],
                                              state_file(state_dir, i))
                       for i, s in zip(ids, sets)}
        self._last_state = {}
        self._rejections = InputRejections(self)
        self.watch_parameters(self._on_parameters)
        self._ack_pub = SignedPublisher(self, ActuatorAck, topics.ACTUATOR_ACK, keystore, *ids)
        self._status_pub = SignedPublisher(self, ActuatorStatus, topics.ACTUATOR_STATUS, keystore, *ids)
        self.create_subscription(ReleaseCommand, topics.RELEASE_COMMAND.name, self._on_command,
                                 topic_qos(topics.RELEASE_COMMAND))
        self._time.create_timer(1.0 / tick_rate, self._tick)
        self._time.create_timer(1.0 / status_rate, self._publish_all_status)
        self.get_logger().info(f"hosting {', '.join(f'{i} ({s})' for i, s in zip(ids, sets))}; "
                               f"authentication {'on' if key else 'off'}")
        for actuator, core in self._cores.items():
            if core.restored:
                self.get_logger().warn(f"{actuator}: {core.restored} (state file)")
        if not state_dir:
            self.get_logger().warn("state_dir is empty: a restart forgets released hairpins and the command "
                                   "counter (old commands could be replayed)")

    def activate(self) -> None:
        self._publish_all_status()

    def _on_parameters(self, params) -> SetParametersResult:
        updates = {p.name: p.value for p in params if p.name in FAULT_PARAMETERS}
        if not updates:
            return SetParametersResult(successful=True)
        values = {**self._fault_values, **updates}
        try:
            faults = faults_by_actuator(list(self._cores),
                                        **{name.removeprefix("fault_"): values[name] for name in CORE_FAULTS})
            acks_lost = hosted_ids("fault_lose_ack", values["fault_lose_ack"], list(self._cores))
        except (ValueError, TypeError) as error:
            self._rejections.reject(f"{self.get_name()}/set_parameters", str(error))
            return SetParametersResult(successful=False, reason=str(error))
        self._fault_values, self._acks_lost = values, acks_lost
        for actuator, core in self._cores.items():
            core.faults = faults[actuator]
        self.get_logger().warn(f"faults set: {updates}")
        return SetParametersResult(successful=True)

    def _on_command(self, message: ReleaseCommand) -> None:
        core = self._cores.get(message.actuator_id)
        if core is None:
            return
        command, tag = sequencing_msgs.release_command(message)
        now = self._time.now()
        try:
            acks = core.handle(command, now, tag)
        except ForgedCommand as forged:
            self._rejections.reject(topics.RELEASE_COMMAND.name, f"{command.actuator_id}: command "
                                    f"{command.command_id} not answered: {forged}")
            return
        for ack in acks:
            text = (f"{ack.actuator_id}: {getattr(command.action, 'name', command.action)} command "
                    f"{command.command_id} {AckResult(ack.result).name}: {ack.reason}")
            if ack.result == AckResult.REJECTED and ack.command_id == command.command_id:
                self._rejections.reject(topics.RELEASE_COMMAND.name, text)
            elif ack.result == AckResult.FAILED:
                self.get_logger().error(text)
            self._publish_ack(ack)
        self._publish_changed(now)

    def _publish_ack(self, ack) -> None:
        if ack.actuator_id not in self._acks_lost:
            self._ack_pub.publish(sequencing_msgs.ack_msg(ack), ack.actuator_id)

    def _tick(self) -> None:
        now = self._time.now()
        for core in self._cores.values():
            for ack in core.tick(now):
                self._publish_ack(ack)
        self._publish_changed(now)

    def _publish_changed(self, now) -> None:
        """Publish the status of each actuator whose state changed, and log the change: the
        controller's own record of when it armed, fired and released."""
        for actuator, core in self._cores.items():
            previous = self._last_state.get(actuator)
            if previous != core.state:
                status = self._publish_status(core, now)
                self.get_logger().info(f"{actuator}: {ActuatorState(previous).name if previous is not None else '-'}"
                                       f" -> {core.state.name} (last command {status.last_command_id})")

    def _publish_all_status(self) -> None:
        now = self._time.now()
        for core in self._cores.values():
            self._publish_status(core, now)

    def _publish_status(self, core: HairpinActuatorCore, now):
        """Publish one actuator's status; the status published."""
        status = core.status(now)
        self._last_state[status.actuator_id] = status.state
        self._status_pub.publish(sequencing_msgs.actuator_status_msg(status), status.actuator_id)
        return status


def main(args=None):
    run_node(HairpinActuatorNode, args)


if __name__ == "__main__":
    main()
