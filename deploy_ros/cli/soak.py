"""`deploy-ros soak`: many full mock deployments with random faults and process kills; counts
releases fired twice, fired out of order, journal entries lost and bad inputs accepted (all must
be 0). Exit 0 when they are, 1 otherwise. docs/reliability.md has the figures and how to rerun."""
from __future__ import annotations

import tempfile
from pathlib import Path

from deploy_ros.cli import InputError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "soak", help="many mock deployments with random faults and kills, audited",
        description="Run RUNS full mock deployments (deploy-ros launch --nodes-only, this process as "
                    "flight software and operator), each with random process kills and restarts, hairpin "
                    "faults, a sensor dropout and the catalogue of bad inputs, then count releases fired "
                    "twice, fired out of order, journal entries lost and bad inputs accepted.")
    parser.add_argument("--runs", type=int, default=20, help="number of deployments (default 20)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the fault scenarios (default 1)")
    parser.add_argument("--domain", type=int, default=150, help="ROS_DOMAIN_ID of the runs (default 150)")
    parser.add_argument("--out", metavar="DIR", help="directory for the runs and soak.json, new or without "
                                                     "runs in it (default: a new temporary directory)")
    parser.set_defaults(func=run)


def run(args) -> int:
    from deploy_ros.soak.campaign import COUNTS, SUMMARY, run_soak
    from deploy_ros.soak.runner import nodes_on_domain

    if args.runs < 1:
        raise InputError("--runs", f"{args.runs} must be at least 1")
    if not 1 <= args.domain <= 232:
        raise InputError("--domain", f"{args.domain} is outside 1..232")
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="deploy-ros-soak-"))
    if out.exists() and (not out.is_dir() or any(out.glob("run-*")) or (out / SUMMARY).exists()):
        raise InputError("--out", f"{out} already holds a soak (or is not a directory): pick a new directory")
    running = nodes_on_domain(args.domain)
    if running:
        raise InputError("--domain", f"ROS domain {args.domain} already has nodes running ({', '.join(running)}): "
                                     f"stop them (a stopped soak's leftovers?) or pick another domain")
    out.mkdir(parents=True, exist_ok=True)

    def show(index, scenario, result, counts) -> None:
        print(f"run {index + 1}/{args.runs}: {'deployed' if result.deployed else 'NOT deployed'} "
              f"({result.outcome}) in {result.duration_s:.1f} s, {result.goals} goal(s); {scenario.describe()}; "
              f"counts {[getattr(counts, n) for n in COUNTS]}" + "".join(f"\n    {d}" for d in counts.details),
              flush=True)

    summary = run_soak(out, args.runs, args.seed, args.domain, show)
    print(f"soak: {args.runs} runs in {summary['wall_time_s']:.0f} s, {summary['deployed']} deployed, "
          f"{summary['fires']} FIRE commands, {summary['bad_inputs_refusals_asked']} refusals of bad input asked; "
          f"fired twice {summary['fired_twice']}, fired out of order {summary['fired_out_of_order']}, journal "
          f"entries lost {summary['journal_entries_lost']}, bad inputs accepted {summary['bad_inputs_accepted']} "
          f"({out / SUMMARY})", flush=True)
    return 0 if not any(summary[n] for n in COUNTS) else 1
