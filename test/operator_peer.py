"""A process on the deployment's domain without the operator key (rclpy and deploy_ros_msgs only):
performs the requests named on the command line, in order, unsigned, or with a signature of its
own ("forged-" prefix: 64 random bytes and a large counter), and prints one line per answer:

    RESULT {"request": ..., "accepted": bool, "message": str, ...}

then DONE. Requests: goal, resume, hold, abort, confirm:<step>, check:<file>, load:<file>
(ValidateSequence with the file's contents; load = true for load).
"""
import json
import os
import sys
import time

import rclpy
from builtin_interfaces.msg import Time
from deploy_ros_msgs.action import RunDeployment
from deploy_ros_msgs.srv import ConfirmStep, OperatorCommand, ValidateSequence
from rclpy.action import ActionClient

TIMEOUT_S = 30.0


def wait(node, future, what):
    deadline = time.monotonic() + TIMEOUT_S
    while not future.done():
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise SystemExit(f"no answer to {what}")
    return future.result()


def authenticate(request, forged: bool, now: Time):
    request.stamp = now
    if forged:
        request.auth_counter = time.time_ns() * 10
        request.auth_tag = list(os.urandom(64))
    return request


def call(node, service_type, name, request):
    client = node.create_client(service_type, name)
    if not client.wait_for_service(timeout_sec=TIMEOUT_S):
        raise SystemExit(f"service {name} not available")
    return wait(node, client.call_async(request), name)


def perform(node, action: ActionClient, item: str) -> dict:
    forged = item.startswith("forged-")
    verb, _, argument = item.removeprefix("forged-").partition(":")
    now = node.get_clock().now().to_msg()
    if verb == "goal":
        if not action.wait_for_server(timeout_sec=TIMEOUT_S):
            raise SystemExit("no run_deployment server")
        handle = wait(node, action.send_goal_async(authenticate(RunDeployment.Goal(), forged, now)), "goal")
        if not handle.accepted:
            return {"accepted": False, "message": "goal rejected"}
        result = wait(node, handle.get_result_async(), "goal result").result
        return {"accepted": result.success, "message": result.reason}
    if verb in ("hold", "resume", "abort"):
        request = authenticate(OperatorCommand.Request(reason=f"peer {verb}"), forged, now)
        response = call(node, OperatorCommand, f"/sequencer/{verb}", request)
        return {"accepted": response.accepted, "message": response.message, "state": response.state}
    if verb == "confirm":
        request = authenticate(ConfirmStep.Request(step_index=int(argument)), forged, now)
        response = call(node, ConfirmStep, "/sequencer/confirm_step", request)
        return {"accepted": response.accepted, "message": response.message, "state": response.state}
    if verb in ("check", "load"):
        with open(argument, encoding="utf-8") as file:
            contents = file.read()
        request = authenticate(ValidateSequence.Request(sequence_yaml=contents, load=verb == "load"), forged, now)
        response = call(node, ValidateSequence, "/sequencer/validate", request)
        return {"accepted": response.valid, "loaded": response.loaded, "message": "; ".join(response.errors),
                "sequence_id": response.sequence_id}
    raise SystemExit(f"unknown request {item!r}")


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("operator_peer")
    action = ActionClient(node, RunDeployment, "/sequencer/run_deployment")
    for item in sys.argv[1:]:
        print("RESULT " + json.dumps({"request": item, **perform(node, action, item)}), flush=True)
    print("DONE", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
