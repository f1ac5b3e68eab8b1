"""CPU time of the monitor judging one measurement, in process: DivergenceMonitor.add_measured on the
launched configuration (MonitorConfig(stale_timeout_s=0.5)), a structure that moves exactly as
predicted, sampled at 50 Hz with the sensors' noise and bias, against the predictor's stream.

    .venv/bin/python tools/judge_cpu.py [--samples 250] [--repeats 5] [--baseline TREE] [--json]

Per step kind, a held step (the uncoil) and a release: the best of --repeats runs of the mean CPU
time (time.process_time) per add_measured. --baseline runs the same measurement on another source
tree (e.g. a worktree of an older main) in a process of its own, alternately with this one, in
the same invocation: the speedup is the ratio of the two, per step kind.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

TREE = Path(__file__).resolve().parent.parent
STEPS = {"held (uncoil)": 0, "release (set 1)": 1}


def measure(samples: int, repeats: int) -> dict[str, float]:
    """Best-of-`repeats` mean CPU microseconds per add_measured, per step kind, in this process."""
    import numpy as np

    from deploy_ros.kinematics.structure_file import load_structure
    from deploy_ros.mock.structure import Plant, StructureSimulator
    from deploy_ros.model.structure import ARMS
    from deploy_ros.monitoring.alignment import ExpectedPoint
    from deploy_ros.monitoring.monitor import DivergenceMonitor, MonitorConfig
    from deploy_ros.prediction.envelope import EnvelopeModel
    from deploy_ros.prediction.path import AdmissiblePaths
    from deploy_ros.prediction.timeline import DeploymentTimeline
    from deploy_ros.sequencing.sequence import DEFAULT_SEQUENCE, load_validated

    sequence = load_validated(DEFAULT_SEQUENCE)
    timeline = DeploymentTimeline(load_structure()[0], sequence.steps, 2.0)
    paths = AdmissiblePaths(timeline)

    def one_run(step: int) -> float:
        plant = StructureSimulator(timeline, sequence.actuator_sets, Plant.as_predicted(timeline), seed=3)
        monitor = DivergenceMonitor(paths, MonitorConfig(stale_timeout_s=0.5))
        envelopes = EnvelopeModel(timeline.timing, len(timeline.scheme))
        release = timeline.release_of_step.get(step)
        if release is not None:
            for actuator in sequence.actuator_sets[timeline.steps[step].set_id]:
                plant.on_released(actuator, 0.0)
        released = np.zeros(ARMS) if release is not None else np.full(ARMS, np.nan)
        total = 0.0
        for k in range(samples):
            t = k * 0.02
            monitor.add_expected(ExpectedPoint(t, step, 0.5, envelopes.envelope(release, released)), now=t)
            sample = plant.sample(t - 0.005, step)
            start = time.process_time()
            reason = monitor.add_measured(sample, now=t)
            total += time.process_time() - start
            if reason is not None:
                raise RuntimeError(f"measurement refused: {reason}")
        return total / samples * 1e6

    return {kind: round(min(one_run(step) for _ in range(repeats)), 1) for kind, step in STEPS.items()}


def measure_tree(tree: Path, samples: int, repeats: int) -> dict[str, float]:
    """measure() in a process of its own with `tree` first on the path."""
    output = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--samples", str(samples), "--repeats",
                             str(repeats), "--json", "--here"], env={**os.environ, "PYTHONPATH": str(tree)},
                            cwd=tree, capture_output=True, text=True, check=True).stdout
    return json.loads(output)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=250, help="measurements per run (default 250: 5 s at 50 Hz)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per step kind, the best counts (default 5)")
    parser.add_argument("--baseline", type=Path, help="another source tree, measured alternately in the same run")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--here", action="store_true", help=argparse.SUPPRESS)  # measure in this process only
    args = parser.parse_args()
    if args.here:
        print(json.dumps(measure(args.samples, args.repeats)))
        return 0
    trees = {"current": TREE} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    best: dict[str, dict[str, float]] = {name: {} for name in trees}
    for _ in range(3):  # alternate, so that a busy moment of the machine hits both
        for name, tree in trees.items():
            for kind, us in measure_tree(tree, args.samples, args.repeats).items():
                best[name][kind] = min(us, best[name].get(kind, float("inf")))
    result = {"us_per_measurement": best}
    if args.baseline:
        result["speedup"] = {kind: round(best["baseline"][kind] / best["current"][kind], 2) for kind in STEPS}
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    for kind in STEPS:
        line = f"{kind:<16} current {best['current'][kind]:8.1f} us"
        if args.baseline:
            line += f"  baseline {best['baseline'][kind]:8.1f} us  speedup {result['speedup'][kind]:.2f}x"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
