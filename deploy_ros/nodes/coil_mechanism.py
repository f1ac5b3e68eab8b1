"""Coil mechanism node: the mock uncoiling drum and cord tensioner (CoilMechanismCore)."""
from __future__ import annotations


from deploy_ros_msgs.msg import CoilCommand, CoilState
from rcl_interfaces.msg import SetParametersResult

from deploy_ros.mock.coil import CoilConfig, CoilMechanismCore
from deploy_ros.model import topics
from deploy_ros.nodes import sequencing_msgs
from deploy_ros.nodes.common import (
    InputRejections, ManagedNode, NodeClock, declare, declare_key_dir, finite_positive, load_keystore, state_file,
    value)
from deploy_ros.model.validation import is_finite_number
from deploy_ros.nodes.node_main import run_node
from deploy_ros.nodes.qos import topic_qos
from deploy_ros.nodes.signing import SignedPublisher
from deploy_ros.security.keys import COIL_MECHANISM, SEQUENCER

CONFIG_DESCRIPTIONS = {
    "drum_radius_m": "drum (hub) radius the arms wrap, m",
    "arm_length_m": "length of arm paid out from coiled to fully extended, m",
    "max_rate_rad_s": "highest drum rate accepted, rad/s",
    "max_accel_rad_s2": "drum acceleration limit, rad/s^2",
    "max_cord_tension_n": "highest cord tension accepted, N",
    "tension_rate_n_s": "cord tension ramp, N/s",
    "future_tolerance_s": "command stamp ahead of this clock allowed, s",
    "max_command_lifetime_s": "longest expires - stamp of a command, s",
}


def jam_extension(value: float) -> float | None:
    """fault_jam_at_extension: < 0 means no jam, else 0..1 (ValueError otherwise)."""
    if not is_finite_number(value) or value > 1:
        raise ValueError(f"parameter fault_jam_at_extension = {value!r} must be < 0 (none) or within 0..1")
    return None if value < 0 else float(value)


class CoilMechanismNode(ManagedNode):
    """Mock coil mechanism: uncoils at the commanded drum rate (acceleration limited) up to the
    commanded extension, brakes, then tensions the diagonal cords; a jam can be injected.

    Subscribes:
        /deploy/coil_command (deploy_ros_msgs/CoilCommand): UNCOIL, STOP, TENSION_CORDS,
            RELEASE_BRAKE (signed by the sequencer when key_dir is set).
    Publishes:
        /deploy/coil_state (deploy_ros_msgs/CoilState, signed) at rate_hz: state, drum angle, extension,
            rate, brake, cord tension, last accepted and rejected command ids, fault.
        /deploy/input_rejections (deploy_ros_msgs/InputRejection): every command rejected.
    Parameters:
        drum_radius_m (double, 0.1); arm_length_m (double, 1.2): full extension is
            arm_length_m / drum_radius_m rad of drum.
        max_rate_rad_s (double, 2.0); max_accel_rad_s2 (double, 1.0);
        max_cord_tension_n (double, 4.0); tension_rate_n_s (double, 2.0);
        future_tolerance_s (double, 0.5); max_command_lifetime_s (double, 30.0): longest
            expires - stamp a command may claim.
        key_dir (string, ""): keystore: commands must carry the sequencer's signature, states
            are signed as coil_mechanism; "" = authentication off.
        state_dir (string, ""): directory of the state file <node name>.json that carries the
            command counter, drum angle and state over a restart; "" = not kept.
        rate_hz (double, 20.0): state publication (and integration) rate. Time (NodeClock):
            motion and the timer on the steady clock, command expiry and stamps on the ROS clock.
        fault_jam_at_extension (double, -1.0, settable at run time): jam the drum when uncoiling
            reaches this extension (0..1); < 0 = no jam.
    """

    def __init__(self):
        super().__init__("coil_mechanism")
        self._time = NodeClock(self)
        defaults = CoilConfig()
        for name, text in CONFIG_DESCRIPTIONS.items():
            declare(self, name, getattr(defaults, name), text)
        declare_key_dir(self)
        declare(self, "state_dir", "", "directory of the state file; empty = not kept", read_only=True)
        declare(self, "rate_hz", 20.0, "state rate, Hz")
        declare(self, "fault_jam_at_extension", -1.0, "jam when uncoiling reaches this extension; < 0 = none")

    def configure(self) -> None:
        config = CoilConfig(**{name: finite_positive(name, value(self, name)) for name in CONFIG_DESCRIPTIONS})
        keystore = load_keystore(self, (COIL_MECHANISM,))
        state_dir = value(self, "state_dir")
        rate = finite_positive("rate_hz", value(self, "rate_hz"))
        jam = jam_extension(value(self, "fault_jam_at_extension"))
        self._core = CoilMechanismCore(config, keystore and keystore.public_key(SEQUENCER), jam, state_file(state_dir, self.get_name()))
        self._rejections = InputRejections(self)
        self.watch_parameters(self._on_parameters)
        self._pub = SignedPublisher(self, CoilState, topics.COIL_STATE, keystore, COIL_MECHANISM)
        self.create_subscription(CoilCommand, topics.COIL_COMMAND.name, self._on_command,
                                 topic_qos(topics.COIL_COMMAND))
        self._time.create_timer(1.0 / rate, self._publish)
        self.get_logger().info(f"full extension at {config.full_extension_angle_rad:.3g} rad of drum; "
                               f"authentication {'on' if keystore else 'off'}")
        if self._core.restored:
            self.get_logger().warn(f"{self._core.restored} (state file)")
        elif not state_dir:
            self.get_logger().warn("state_dir is empty: a restart forgets the command counter and the drum angle")

    def _on_parameters(self, params) -> SetParametersResult:
        for param in params:
            if param.name == "fault_jam_at_extension":
                try:
                    self._core.jam_at_extension = jam_extension(param.value)
                except ValueError as error:
                    self._rejections.reject(f"{self.get_name()}/set_parameters", str(error))
                    return SetParametersResult(successful=False, reason=str(error))
                self.get_logger().warn(f"fault set: fault_jam_at_extension = {param.value}")
        return SetParametersResult(successful=True)

    def _on_command(self, message: CoilCommand) -> None:
        command, tag = sequencing_msgs.coil_command(message)
        reason = self._core.handle(command, self._time.now(), tag)
        if reason is not None:
            self._rejections.reject(topics.COIL_COMMAND.name, f"command {command.command_id}: {reason}")
        self._publish()

    def _publish(self) -> None:
        self._pub.publish(sequencing_msgs.coil_state_msg(self._core.step(self._time.now())))


def main(args=None):
    run_node(CoilMechanismNode, args)


if __name__ == "__main__":
    main()
