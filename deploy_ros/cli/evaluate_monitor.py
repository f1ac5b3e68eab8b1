"""`deploy-ros evaluate-monitor`: Monte-Carlo false alarms and detection latency of the divergence
monitor on simulated structures that differ from the prediction, per plant class (docs/monitor.md)."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from deploy_ros.cli import InputError

JSON_NAME = "monitor_evaluation.json"
CHART_NAME = "monitor_latency_vs_false_alarms.png"
TRADEOFF_NAME = "monitor_tradeoff.png"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate-monitor", help="false alarms and detection latency of the monitor (Monte Carlo, per plant class)",
        description="Simulate healthy deployments of structures that differ from the prediction (time scale, "
                    "per-arm spread, sensor bias and noise, dynamics of drawn properties; see the plant classes) "
                    "and each fault class at random onsets; report the false alarms per healthy run and, per "
                    "fault, the fraction detected and the median and 95th-percentile latency from onset, for the "
                    "default setting on --runs runs per class and for the sweep of settings on --sweep-runs.")
    parser.add_argument("--runs", type=int, default=1000, help="runs per plant class, default setting (default 1000)")
    parser.add_argument("--sweep-runs", type=int, default=100,
                        help="runs per plant class for every other setting (default 100; 0: no sweep)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON instead of a table")
    parser.add_argument("--out", type=Path, help=f"directory for {JSON_NAME}, {CHART_NAME} and {TRADEOFF_NAME}")
    parser.set_defaults(func=run)


def run(args) -> int:
    for name in ("runs", "workers"):
        if getattr(args, name) < 1:
            raise InputError(f"--{name}", f"must be >= 1, got {getattr(args, name)}")
    if args.sweep_runs < 0:
        raise InputError("--sweep-runs", f"must be >= 0, got {args.sweep_runs}")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise InputError("--out", f"{args.out} exists and is not a directory")
    from deploy_ros.studies.monitor_evaluation import evaluate, sweep_settings

    started = time.monotonic()
    settings = sweep_settings()
    result = evaluate(settings[:1], args.runs, seed=args.seed, workers=args.workers)
    if args.sweep_runs:
        result["sweep"] = evaluate(settings, args.sweep_runs, seed=args.seed, workers=args.workers)
    result["runtime_s"] = round(time.monotonic() - started, 1)
    if args.out is not None:
        from deploy_ros.plotting.monitor_evaluation import latency_chart, tradeoff_chart

        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / JSON_NAME).write_text(json.dumps(result, indent=2) + "\n")
        written = [args.out / JSON_NAME]
        if args.sweep_runs:
            written += [latency_chart(result["sweep"], args.out / CHART_NAME),
                        tradeoff_chart(result["sweep"], args.out / TRADEOFF_NAME)]
        print("wrote " + ", ".join(str(path) for path in written), file=sys.stderr)
    print(json.dumps(result, indent=2) if args.json else table(result))
    return 0


def _row(name: str, figures: dict, faults: list[str]) -> str:
    cells = []
    for fault in faults:
        entry = figures["faults"][fault]
        median, p95 = entry["latency_median_s"], entry["latency_p95_s"]
        cells.append(f"{100 * entry['detected_fraction']:5.1f}% " +
                     ("     -     -" if median is None else f"{median:6.3f}{p95:6.3f}").rjust(16))
    return f"{name:<38} {figures['false_alarms']:>5}  " + "  ".join(cells)


def table(result: dict) -> str:
    """Per plant class then per setting: false alarms in healthy runs, then per fault detected % /
    median / p95 latency (s)."""
    faults = list(result["default"]["faults"])
    header = f"{'':<38} {'FA':>5}  " + "  ".join(f"{fault:>23}" for fault in faults)
    lines = [f"default setting, {result['runs']} runs per plant class, seed {result['seed']}, "
             f"{result['runtime_s']} s; per fault: detected % / median / p95 latency from onset, s", header]
    lines += [_row(name, per["default"], faults) for name, per in result["plant_classes"].items()]
    lines.append(_row("all classes", result["default"], faults))
    if "sweep" in result:
        lines += ["", f"settings, {result['sweep']['runs']} runs per plant class, all classes", header]
        lines += [_row(entry["name"], entry, faults) for entry in result["sweep"]["detectors"]]
    return "\n".join(lines)
