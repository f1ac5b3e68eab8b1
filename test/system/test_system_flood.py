"""A deployment under a flood, over real DDS with every node its own process: 2,400 refusable
forgeries a second over every input topic for 5 s, from another process (deploy_ros.soak.flood),
timed over the end of the uncoil and the first release. The deployment completes: it may hold while
its inputs are drowned, fires nothing while it holds, goes on by itself once it hears everything
again (docs/sequencer.md, "Liveness"), and fires every hairpin once, in order."""
import sys

from system_harness import ALL_ACTUATORS, launch, observe, run_to_exit, system_config

from deploy_ros.soak.audit import FORGED_COMMAND_ID
from deploy_ros.soak.flood import INPUT_TOPICS

LIVENESS = ("actuator status lost", "monitor silent", "STALE", "no acknowledgement", "measurement", "no monitor report")
"""What a hold for lost liveness names (a hold for anything else would be the flood acting)."""


def test_a_flood_over_every_input_topic_holds_at_most_and_the_deployment_completes(tmp_path, spawn, ros_node):
    seen = observe(ros_node)
    launcher = launch(spawn, system_config(tmp_path, uncoil_rate=1.0), tmp_path / "run")
    flooder = spawn([sys.executable, "-m", "deploy_ros.soak.flood", "--rate", "2400", "--seconds", "5",
                     "--from-extension", "0.7"], name="flooder")
    assert run_to_exit(ros_node, launcher, timeout=150) == 0, launcher.output()
    flooder.wait_for_output(r"flood ended: (\d+) sent", 30)
    output = launcher.output()
    assert "DEPLOYED in" in output and "NOT DEPLOYED" not in output

    events = [(t, e) for t, e in seen.events]
    codes = [e.code for _, e in events]
    assert "ABORTED" not in codes, codes
    fires = [e.actuator_id for _, e in events if e.code == "FIRE_SENT"]
    assert sorted(fires) == ALL_ACTUATORS and sorted(fires[:4]) == ALL_ACTUATORS[:4]  # once each, set 1 first
    genuine = [c for _, c in seen.commands if c.command_id < FORGED_COMMAND_ID and c.action == 2]
    assert sorted(c.actuator_id for c in genuine) == ALL_ACTUATORS  # the FIREs on the wire: the same eight
    # Every hold was for lost liveness, ended by itself, and nothing was armed or fired while it lasted.
    held = None
    for _, event in events:
        if event.code == "HOLD":
            assert any(cause in event.detail for cause in LIVENESS), event.detail
            held = event
        elif event.code == "RESUMED":
            assert held is not None and event.detail.startswith("resumed by itself"), event.detail
            held = None
        elif event.code in ("ARM_SENT", "FIRE_SENT"):
            assert held is None, f"{event.code} while held: {held.detail}"
    assert held is None
    # The forgeries reached the nodes and were refused, on every flooded topic; no command acted on.
    refused = {r.interface for _, r in seen.rejections
               if "authentication failed" in r.reason or "check budget" in r.reason}
    assert refused >= {topic.name for topic in INPUT_TOPICS}, sorted({t.name for t in INPUT_TOPICS} - refused)
    print(f"\n{flooder.output().strip().splitlines()[-1]}; holds: "
          f"{[e.detail[:80] for _, e in events if e.code == 'HOLD']}")
