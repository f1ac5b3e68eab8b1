"""tools/predictor_cpu.py runs: its smallest case, the release scenario the node once failed to
stream in, with the floor measured first, so that the benchmark cannot rot unseen. Figures are
the benchmark's, not asserted here."""
import json
import subprocess
import sys
from pathlib import Path

TOOL = Path(__file__).resolve().parents[2] / "tools" / "predictor_cpu.py"


def test_the_predictor_benchmark_streams_a_release_and_measures_its_floor(ros_environ):
    done = subprocess.run([sys.executable, str(TOOL), "--scenario", "releasing", "--rate", "50", "--seconds", "0.5"],
                          env=ros_environ, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    floor, releasing = (json.loads(line) for line in done.stdout.splitlines())
    assert floor["scenario"] == "floor" and releasing["scenario"] == "releasing"
    assert floor["received_hz"] > 0 and releasing["received_hz"] > 0
    assert releasing["released"] and "ratio" in releasing  # None while the floor is below /proc's 10 ms
