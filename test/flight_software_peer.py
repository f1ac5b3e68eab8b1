"""Flight software, as an integrator would write it from docs/interfaces.md: rclpy and the
generated deploy_ros_msgs interfaces only (no deploy_ros import).

It takes the place of the launcher and of the structure's sensors:
* publishes /deploy/measured_configuration: a copy of the expected configuration (a structure that
  does exactly what the predictor says) until told to inject a fault, then the same with
  --inject-deg added to the outer fold of --arm / --square;
* waits for the system to be up as docs/architecture.md says: /lifecycle_manager/get_state ACTIVE
  (lifecycle_msgs, the standard managed-node interface);
* validates the loaded sequence (/sequencer/validate) and runs it (/sequencer/run_deployment),
  following feedback, /deploy/sequence_state and /deploy/sequence_events;
* injects the fault once the deployment is RUNNING in the step named --inject-at-step, and waits
  for a DivergenceReport that flags that arm and square.

With --keystore (the run's keystore directory) it signs as docs/security.md says: the measured
configuration as the `sensor` principal, the goal as the `operator`.

Prints one JSON object per line (what it saw), and "DONE" with the action result at the end.
"""
import argparse
import json
import struct
import sys
import time
from fractions import Fraction
from pathlib import Path

import rclpy
from deploy_ros_msgs.action import RunDeployment
from deploy_ros_msgs.msg import DivergenceReport, SequenceEvent, SequenceState, StructureConfiguration
from deploy_ros_msgs.srv import ValidateSequence
from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message


def qos(reliable: bool, latched: bool, depth: int) -> QoSProfile:
    """A QoS profile as the interface control document lists it."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def topic_signer(keystore: str, principal: str, message_type):
    """A function that turns a message into the signed bytes to publish (docs/interfaces.md:
    Ed25519 over label, zero byte, the serialization up to auth_tag's length word)."""
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
    key = Ed25519PrivateKey.from_private_bytes((Path(keystore) / f"{principal}.key").read_bytes())
    label = f"deploy_ros/{message_type.__name__}/v1".encode() + b"\0"
    last = [0]

    def sign(message) -> bytes:
        last[0] = max(last[0] + 1, time.time_ns())
        message.auth_counter, message.auth_tag = last[0], []
        raw = serialize_message(message)
        end = len(raw) - 4 if (len(raw) - 8) % 8 == 0 else len(raw) - 8  # the tag's length word
        return raw[:end] + struct.pack("<I", 64) + key.sign(label + raw[:end])
    return sign


def signed_goal(keystore: str):
    """A RunDeployment goal for the loaded sequence, signed by the operator: Ed25519 over the label
    deploy_ros/RunDeployment/v1, a zero byte, then sequence_checksum (uint32 length, UTF-8),
    step_mode (one byte), stamp (int64 ns) and auth_counter (uint64), all big-endian."""
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
    goal = RunDeployment.Goal(sequence_checksum="", step_mode=False)
    if not keystore:
        return goal
    key = Ed25519PrivateKey.from_private_bytes((Path(keystore) / "operator.key").read_bytes())
    # The stamp as the receiver reads it: float seconds, whose nearest nanoseconds are what is signed.
    stamp_ns = round(Fraction(time.time()) * 10**9)
    goal.stamp.sec, goal.stamp.nanosec = divmod(stamp_ns, 10**9)
    goal.auth_counter = time.time_ns()
    checksum = goal.sequence_checksum.encode()
    fields = (struct.pack(">I", len(checksum)) + checksum
              + struct.pack(">?qQ", goal.step_mode, stamp_ns, goal.auth_counter))
    goal.auth_tag = list(key.sign(b"deploy_ros/RunDeployment/v1\0" + fields))
    return goal


def say(**fields) -> None:
    print(json.dumps(fields), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--inject-at-step", default="uncoil")
    parser.add_argument("--arm", type=int, default=2)
    parser.add_argument("--square", type=int, default=1)
    parser.add_argument("--inject-deg", type=float, default=30.0)
    parser.add_argument("--timeout", type=float, default=60.0)
    parser.add_argument("--keystore", default="", help="the run's keystore directory; empty = sign nothing")
    args = parser.parse_args()

    rclpy.init()
    node = rclpy.create_node("flight_software")
    seen = {"state": None, "events": [], "reports": 0, "injecting": False, "flagged": None, "feedback": 0}
    measured = node.create_publisher(StructureConfiguration, "/deploy/measured_configuration", qos(False, False, 10))
    sign_measured = args.keystore and topic_signer(args.keystore, "sensor", StructureConfiguration)

    def on_expected(message: StructureConfiguration) -> None:
        if seen["injecting"]:
            for square in message.squares:
                if square.arm == args.arm and square.square == args.square:
                    square.outer_fold_deg += args.inject_deg
        message.step_progress = float("nan")  # unknown, as for any measurement
        measured.publish(sign_measured(message) if sign_measured else message)

    def on_state(message: SequenceState) -> None:
        previous = seen["state"]
        seen["state"] = message
        if previous is None or (previous.state, previous.step_index) != (message.state, message.step_index):
            say(kind="state", state=message.state, step_index=message.step_index, step_id=message.step_id,
                reason=message.reason, released_sets=list(message.released_sets))

    def on_event(message: SequenceEvent) -> None:
        seen["events"].append(message.code)
        say(kind="event", code=message.code, step_id=message.step_id, actuator_id=message.actuator_id,
            detail=message.detail)

    def on_report(message: DivergenceReport) -> None:
        seen["reports"] += 1
        flagged = [(c.arm, c.square, c.channel) for c in message.channels if c.level != DivergenceReport.OK]
        if seen["injecting"] and seen["flagged"] is None and message.level in (DivergenceReport.WARN,
                                                                               DivergenceReport.FATAL):
            seen["flagged"] = flagged
            say(kind="divergence", level=message.level, summary=message.summary, flagged=flagged)

    node.create_subscription(StructureConfiguration, "/deploy/expected_configuration", on_expected,
                             qos(False, False, 10))
    node.create_subscription(SequenceState, "/deploy/sequence_state", on_state, qos(True, True, 1))
    node.create_subscription(SequenceEvent, "/deploy/sequence_events", on_event, qos(True, True, 100))
    node.create_subscription(DivergenceReport, "/deploy/divergence", on_report, qos(True, False, 20))
    validate = node.create_client(ValidateSequence, "/sequencer/validate")
    action = ActionClient(node, RunDeployment, "/sequencer/run_deployment")
    deadline = time.monotonic() + args.timeout

    def spin_until(predicate, what: str):
        while not predicate():
            if time.monotonic() > deadline:
                say(kind="timeout", waiting_for=what)
                sys.exit(3)
            rclpy.spin_once(node, timeout_sec=0.05)

    manager = node.create_client(GetState, "/lifecycle_manager/get_state")

    def system_active() -> bool:
        spin_until(manager.service_is_ready, "the lifecycle manager")
        answer = manager.call_async(GetState.Request())
        spin_until(answer.done, "the lifecycle manager's state")
        if answer.result().current_state.id != State.PRIMARY_STATE_ACTIVE:
            time.sleep(0.2)
            return False
        return True

    spin_until(system_active, "every node ACTIVE")
    say(kind="system", active=True)
    spin_until(lambda: seen["state"] is not None and seen["state"].state == SequenceState.READY, "READY")
    spin_until(lambda: validate.service_is_ready() and action.server_is_ready() and seen["reports"] > 3,
               "the services, the action and the monitor")
    future = validate.call_async(ValidateSequence.Request())  # empty contents: check the loaded sequence
    spin_until(future.done, "the validation")
    checked = future.result()
    say(kind="validated", valid=checked.valid, sequence_id=checked.sequence_id, step_count=checked.step_count,
        errors=list(checked.errors))

    def on_feedback(message) -> None:
        seen["feedback"] += 1

    sent = action.send_goal_async(signed_goal(args.keystore), feedback_callback=on_feedback)
    spin_until(sent.done, "the goal response")
    goal = sent.result()
    say(kind="goal", accepted=goal.accepted)
    result_future = goal.get_result_async()
    spin_until(lambda: seen["state"].state == SequenceState.RUNNING and seen["state"].step_id == args.inject_at_step,
               f"RUNNING in step {args.inject_at_step}")
    seen["injecting"] = True
    say(kind="injecting", arm=args.arm, square=args.square, outer_fold_deg=args.inject_deg)
    spin_until(lambda: seen["flagged"] is not None, "a divergence report")
    spin_until(result_future.done, "the action result")
    # Events travel on their own topic: the last ones may arrive after the result.
    spin_until(lambda: "ABORTED" in seen["events"] or "COMPLETE" in seen["events"], "the final event")
    result = result_future.result().result
    say(kind="result", success=result.success, final_state=result.final_state, reason=result.reason,
        released_sets=list(result.released_sets), feedback_count=seen["feedback"])
    project = sorted(name for name in sys.modules
                     if name.split(".")[0] == "deploy_ros")  # deploy_ros_msgs is not deploy_ros
    say(kind="modules", project_modules=project)
    print("DONE", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
