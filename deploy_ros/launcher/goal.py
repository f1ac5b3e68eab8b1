"""Send one run's RunDeployment goal as its operator and wait for the result: what
`ros2 launch deploy_ros deploy.launch.py start_deployment:=true` runs, since an unsigned
`ros2 action send_goal` is refused when the run authenticates.

    python -m deploy_ros.launcher.goal --run-dir RUN_DIR [--timeout S]

The goal is signed with the operator key of RUN_DIR's keystore (unsigned when the run has none)
and sent once the system is ready, by the readiness wait of `deploy-ros launch` (every actuator
is not checked: the sequence is the sequencer's). Prints the feedback's step changes and the
result; exit 0 when the deployment completed, 1 when it did not or the system was not ready
within the timeout, 2 on bad arguments.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

NODE_NAME = "run_deployment_goal"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m deploy_ros.launcher.goal", description=__doc__.splitlines()[0])
    parser.add_argument("--run-dir", required=True, type=Path, help="the run directory (its keystore signs the goal)")
    parser.add_argument("--timeout", type=float, default=600.0, help="give up after this many seconds")
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.utilities import get_default_context

    from deploy_ros.launcher.client import OperatorClient
    from deploy_ros.launcher.config import RUN_KEYSTORE
    from deploy_ros.launcher.operator_key import run_operator_key
    from deploy_ros.launcher.readiness import wait_ready
    from deploy_ros.security.keys import Keystore

    keystore = args.run_dir / RUN_KEYSTORE
    rclpy.init()
    client = OperatorClient(get_default_context(), NODE_NAME, Keystore.load(keystore) if keystore.exists() else None,
                            run_operator_key(args.run_dir))
    try:
        deadline = time.monotonic() + args.timeout

        def spin_until(done) -> bool:
            while not done():
                if time.monotonic() > deadline:
                    return False
                client.spin(0.1)
            return True

        problem = wait_ready(client, [], args.timeout, lambda: client.spin(0.1), lambda: None)
        if problem:
            print(problem, file=sys.stderr)
            return 1
        step = [None]

        def on_feedback(message) -> None:
            feedback = message.feedback
            if feedback.step_index != step[0]:
                step[0] = feedback.step_index
                print(f"step {feedback.step_index + 1}/{feedback.step_count} {feedback.step_id}", flush=True)

        sent = client.send_goal(feedback_callback=on_feedback)
        if not spin_until(sent.done) or not sent.result().accepted:
            print("the goal was not accepted", file=sys.stderr)
            return 1
        result_future = client.goal_result()
        if not spin_until(result_future.done):
            print(f"no result within {args.timeout:g} s", file=sys.stderr)
            return 1
        result = result_future.result().result
        print(f"success: {result.success}; released sets: {', '.join(result.released_sets) or 'none'}"
              + (f"; reason: {result.reason}" if result.reason else ""), flush=True)
        return 0 if result.success else 1
    finally:
        client.close()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
