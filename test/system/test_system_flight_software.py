"""A flight-software process (rclpy + deploy_ros_msgs only, test/flight_software_peer.py) drives the
deployment system started by `deploy-ros launch --nodes-only`, in place of the launcher and of
the structure simulator: it validates and runs the sequence through the action, follows state
and events, and sees a divergence report once it injects a wrong measured configuration."""
import json
import sys
from pathlib import Path

from system_harness import launch, observe, system_config

PEER = Path(__file__).resolve().parents[1] / "flight_software_peer.py"
NODES = [n for n in ("sequencer", "coil_mechanism", "hairpin_set1=hairpin_actuator",
                     "hairpin_set2=hairpin_actuator", "predictor", "monitor", "lifecycle_manager")]


def test_flight_software_runs_the_deployment_and_sees_the_divergence_it_injects(tmp_path, spawn, ros_node):
    from deploy_ros_msgs.msg import DivergenceReport, SequenceState

    seen = observe(ros_node)
    system = launch(spawn, system_config(tmp_path, nodes=NODES, uncoil_rate=0.8), tmp_path / "run", "--nodes-only")
    system.wait_for_output(r"^nodes started", 30)
    peer = spawn([sys.executable, str(PEER), "--inject-at-step", "uncoil", "--arm", "2", "--square", "1",
                  "--inject-deg", "30", "--keystore", str(tmp_path / "run" / "keys")], name="flight_software")
    ros_node.spin_until(lambda: peer.poll() is not None, 90, "the flight software to finish")
    assert peer.poll() == 0, peer.output()
    lines = [json.loads(line) for line in peer.output().splitlines() if line.startswith("{")]
    by_kind = {}
    for line in lines:
        by_kind.setdefault(line["kind"], []).append(line)

    assert by_kind["modules"][0]["project_modules"] == []  # only rclpy and the generated interfaces
    assert by_kind["system"] == [{"kind": "system", "active": True}]  # asked the lifecycle manager first
    validated = by_kind["validated"][0]
    assert validated["valid"] and validated["step_count"] == 4 and validated["errors"] == []
    assert by_kind["goal"][0]["accepted"]
    states = [(s["state"], s["step_id"]) for s in by_kind["state"]]
    assert (SequenceState.RUNNING, "uncoil") in states
    codes = [e["code"] for e in by_kind["event"]]
    after_start = by_kind["event"][codes.index("STEP_STARTED"):]
    assert any(e["code"] == "DIVERGENCE" and "arm 2 square 1" in e["detail"] for e in after_start), after_start

    divergence = by_kind["divergence"][0]
    assert divergence["level"] in (DivergenceReport.WARN, DivergenceReport.FATAL)
    assert {(arm, square) for arm, square, _ in divergence["flagged"]} == {(2, 1)}, divergence
    assert "outer_fold" in {channel for _, _, channel in divergence["flagged"]}
    # The default reaction to FATAL is abort: the deployment ends in the safe state, nothing fired.
    result = by_kind["result"][0]
    assert not result["success"] and result["final_state"] == SequenceState.ABORTED
    assert "FATAL" in result["reason"] and result["feedback_count"] > 0
    assert not seen.fires()
    assert system.poll() is None  # the nodes keep running for the operator
