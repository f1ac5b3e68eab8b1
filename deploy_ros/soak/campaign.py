"""A whole soak: `runs` runs, each with a fault scenario drawn from one seeded generator, each
audited; soak.json in the output directory rewritten after every run (a soak stopped early keeps
what it audited, complete: false)."""
from __future__ import annotations

import json
import random
import time
from collections.abc import Callable
from pathlib import Path

from deploy_ros.soak.audit import Counts, audit
from deploy_ros.soak.faults import FaultScenario, draw_scenario
from deploy_ros.soak.runner import RunResult, run_once

COUNTS = ("fired_twice", "fired_out_of_order", "journal_entries_lost", "bad_inputs_accepted")
"""The four counts that must stay 0, as soak.json names them."""

SUMMARY = "soak.json"


def run_soak(out: Path, runs: int, seed: int, domain_id: int,
             on_run: Callable[[int, FaultScenario, RunResult, Counts], None]) -> dict:
    """Carry out the soak in `out` (run-NNNN directories and SUMMARY) on ROS domain `domain_id`,
    calling on_run(index, scenario, result, counts) after each run; the summary."""
    rng = random.Random(seed)
    totals = dict.fromkeys(COUNTS, 0)
    per_run, started = [], time.monotonic()
    summary: dict = {}
    for index in range(runs):
        scenario = draw_scenario(rng)
        result = run_once(out / f"run-{index:04d}", scenario, domain_id)
        counts = audit(result.observation, result.journal)
        for name in COUNTS:
            totals[name] += getattr(counts, name)
        per_run.append(dict(index=index, faults=scenario.describe(), deployed=result.deployed, outcome=result.outcome,
                            goals=result.goals, duration_s=round(result.duration_s, 1),
                            bad_inputs=sum(len(i.nodes) for i in result.observation.injections),
                            fires=len(result.observation.fires), **{n: getattr(counts, n) for n in COUNTS},
                            details=list(counts.details)))
        on_run(index, scenario, result, counts)
        summary = dict(runs=runs, runs_audited=len(per_run), complete=len(per_run) == runs, seed=seed,
                       deployed=sum(r["deployed"] for r in per_run),
                       bad_inputs_refusals_asked=sum(r["bad_inputs"] for r in per_run),
                       fires=sum(r["fires"] for r in per_run), wall_time_s=round(time.monotonic() - started, 1),
                       **totals, per_run=per_run)
        (out / SUMMARY).write_text(json.dumps(summary, indent=2))
    return summary
