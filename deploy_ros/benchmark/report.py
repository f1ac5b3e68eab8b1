"""One bench run: every method on the same inputs, the stability map, the release histories and
the fidelity per scene, as a JSON-ready dict (stable keys `methods`, `baseline`) and a text table."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .fidelity import fidelity_report, retractor_sweep
from ..dynamics.environment import FLIGHT, GROUND
from ..dynamics.integrate import DEFAULT_DYNAMICS_METHOD, dynamics_method
from ..dynamics.model import build_step_model
from ..dynamics.properties import PROTOTYPE, property_table
from ..dynamics.scenes import Scene
from ..kinematics import methods as km
from ..kinematics.module import Module
from .charts import release_chart, retractor_chart, speed_accuracy_chart, stability_chart
from .sensitivity_charts import fidelity_chart
from .speed_accuracy import TIMED_CALL_S, MethodRecord, bench_dynamics, bench_kinematics
from .stability import DynamicsSweep, KinematicMap, dynamics_stability_map, kinematic_stability_map


@dataclass(frozen=True)
class BenchSettings:
    """How much to measure: kinematic sweep size, map resolution, fidelity-cost repeats, and the
    wall time each timed call may take."""

    samples: int = 128
    map_samples: int = 41
    repeats: int = 3
    timing_budget_s: float = TIMED_CALL_S

    def __post_init__(self):
        for name in ("samples", "map_samples", "repeats"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.timing_budget_s > 0:
            raise ValueError(f"timing_budget_s must be > 0, got {self.timing_budget_s}")


@dataclass(frozen=True)
class BenchRun:
    """Everything one run measured."""

    records: list[MethodRecord]
    baseline: MethodRecord
    kinematic_map: KinematicMap
    dynamics_map: list[DynamicsSweep]
    releases: dict[str, list]
    fidelity: dict  # benchmark.fidelity.fidelity_report
    retractor: list[dict]  # benchmark.fidelity.retractor_sweep in a ground test
    properties: list[dict]  # dynamics.properties.property_table of the benched structure


def run_bench(module: Module, scheme, scenes: list[Scene], settings: BenchSettings = BenchSettings()) -> BenchRun:
    """Measure every method, the stability map, the release histories and the scenes."""
    kinematic, baseline = bench_kinematics(module, settings.samples, budget_s=settings.timing_budget_s)
    dynamics = bench_dynamics(module, scheme)
    outer = module.squares[-1]
    kinematic_map = kinematic_stability_map(outer.L1, outer.b, samples=settings.map_samples)
    dynamics_map = dynamics_stability_map(module, scheme)
    integrate = dynamics_method(DEFAULT_DYNAMICS_METHOD).integrate
    releases = {}
    for where in (FLIGHT, GROUND, GROUND.without_retractor()):
        models = [build_step_model(module, scheme, step, PROTOTYPE, where) for step in range(len(scheme))]
        releases[where.label] = [(integrate(model), model) for model in models]
    return BenchRun([*kinematic, *dynamics], baseline, kinematic_map, dynamics_map, releases,
                    fidelity_report(module, scheme, scenes, repeats=settings.repeats),
                    retractor_sweep(module, scheme, GROUND), property_table(module.section))


def _release_rows(run: BenchRun) -> list[dict]:
    return [{"environment": condition, "step": step + 1, "squares": list(model.squares), "latched": history.latched,
             "time_to_latch_s": history.time_to_latch_s if history.latched else None,
             "final_progress": float(history.p[-1]),
             "peak_fold_rate_rad_s": history.peak_fold_rate_rad_s,
             "peak_strip_rotation_rate_rad_s": np.pi / 2 * history.peak_progress_rate if model.drive.full else None}
            for condition, rows in run.releases.items() for step, (history, model) in enumerate(rows)]


def _finite(value):
    """The document with every non-finite float (a missed latch, a method with no finite result) as None."""
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def as_json(run: BenchRun) -> dict:
    """The bench's JSON document (strict JSON: non-finite numbers are null)."""
    base_ns = run.baseline.ns_per_config
    default = next(r for r in run.records if r.name == km.DEFAULT_METHOD)
    return _finite({
        "methods": [r.as_json(base_ns if r.kind == "kinematics" else None) for r in run.records],
        "baseline": run.baseline.as_json(),
        "default_method": km.DEFAULT_METHOD,
        "default_dynamics_method": DEFAULT_DYNAMICS_METHOD,
        "failure_error_m": km.FAILURE_ERROR_M,
        "targets": {"ns_per_config_max": 200.0, "max_error_m": 1e-12, "speedup_vs_baseline_min": 1000.0,
                    "default_ns_per_config": default.ns_per_config, "default_max_error_m": default.max_error_m,
                    "default_speedup_vs_baseline": base_ns / default.ns_per_config,
                    "met": bool(default.ns_per_config <= 200.0 and (default.max_error_m or 0.0) <= 1e-12
                                and base_ns / default.ns_per_config >= 1000.0 and default.failures == 0)},
        "stability": {"kinematics": run.kinematic_map.summary(),
                      "dynamics": [{"label": s.label, "parameter": s.parameter.tolist(),
                                    "latch_error_s": s.latch_error_s.tolist(),
                                    "failed": s.failed.tolist()} for s in run.dynamics_map]},
        "release_steps": _release_rows(run),
        "fidelity": run.fidelity,
        "retractor": {"environment": GROUND.label, "sweep": run.retractor},
        "dynamics_properties": run.properties,
    })


def _number(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def format_report(document: dict) -> str:
    """The bench as text tables."""
    base = document["baseline"]
    lines = [f"{'method':26} {'kind':10} {'ns/config':>11} {'ns/call':>11} {'max error m':>11} {'failed':>9}"
             f" {'x fsolve':>9}"]
    kinematics = [row for row in document["methods"] if row["kind"] == "kinematics"]
    dynamics = [row for row in document["methods"] if row["kind"] == "dynamics"]
    for row in [*kinematics, base, *dynamics]:
        ratio = row.get("speedup_vs_baseline") or (1.0 if row is base else None)
        lines.append(f"{row['name']:26} {row['kind']:10} {row['ns_per_config']:11.4g} {row['ns_per_call']:11.4g} "
                     f"{_number(row['max_error_m'], '11.2e')} {row['failures']:>4}/{row['inputs']:<4} "
                     f"{_number(ratio, '9.4g')}")
    targets = document["targets"]
    lines += ["", f"default {document['default_method']}: {targets['default_ns_per_config']:.4g} ns/config "
                  f"(target <= 200), max error {targets['default_max_error_m']:.2e} m (<= 1e-12), "
                  f"{targets['default_speedup_vs_baseline']:.4g}x the fsolve baseline (>= 1000): "
                  f"{'met' if targets['met'] else 'MISSED'}", "", "release steps (one-dof, default dynamics method):"]
    for row in document["release_steps"]:
        outcome = (f"latch {row['time_to_latch_s']:.4f} s" if row["latched"]
                   else f"stalled at progress {row['final_progress']:.2f} (no latch in 10 s)")
        lines.append(f"  {row['environment']:21} step {row['step']} squares {row['squares']}: {outcome}, "
                     f"peak fold rate {row['peak_fold_rate_rad_s']:.3f} rad/s")
    lines += ["", "stability (kinematics map: failures / outside declared zone):"]
    for row in document["stability"]["kinematics"]:
        lines.append(f"  {row['name']:26} {row['failures']:4}/{row['inputs']} outside {row['outside_zone']}"
                     f"{'  ' + row['reason'] if row['reason'] else ''}")
    fidelity = document["fidelity"]
    lines += ["", "fidelity levels per environment (errors against the reference):"]
    for where in fidelity["environments"]:
        lines.append(f"  {where['environment']} (reference strip continuity "
                     f"{where['reference_strip_continuity_m']:.1e} m):")
        for level in where["levels"]:
            latches = "; ".join(f"release {r['release']} " + "/".join(_number(t, ".3f") for t in r["latch_s"]) + " s"
                                + ("" if r["credible"] else " (path invalid under the pull)") for r in level["releases"])
            lines.append(f"    {level['level']:13} {1e3 * level['cpu_s']:8.1f} ms  latch error "
                         f"{_number(level['latch_error_s'], '.4f')} s, key points {_number(level['position_error_at_equal_time_m'], '.2e')} m "
                         f"at equal time, {_number(level['position_error_on_path_m'], '.2e')} m on the path; {latches}")
    lines += ["", f"the last release under the retractor ({document['retractor']['environment']}, reference):"]
    for row in document["retractor"]["sweep"]:
        latches = "/".join(_number(t, ".3f") for t in row["latch_s"])
        ratios = "/".join(f"{r:.2f}" for r in row["fold_moment_ratio"])
        lines.append(f"  {row['tension_star_n']:4.2f} N folded: latch {latches} s, fold moment ratio {ratios}: "
                     f"{'valid' if row['valid'] else 'PATH INVALID'}")
    lines += ["", "fidelity per scene:"]
    for scene in fidelity["scenes"]:
        agreement = "as the table" if scene["agrees"] else f"TABLE SAYS {scene['table_level']}"
        lines.append(f"  {scene['scene']:24} {scene['environment']:7} -> {scene['selected']:13} ({agreement}) "
                     f"{1e3 * scene['cost_s']:8.1f} ms vs reference {1e3 * scene['reference_cost_s']:8.1f} ms: "
                     f"{scene['cost_saved_factor']:.3g}x saved")
    return "\n".join(lines)


def write_outputs(run: BenchRun, document: dict, directory: Path) -> list[Path]:
    """bench.json, bench.txt and the five charts in `directory` (created)."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = [directory / "bench.json", directory / "bench.txt"]
    paths[0].write_text(json.dumps(document, indent=2) + "\n")
    paths[1].write_text(format_report(document) + "\n")
    paths.append(speed_accuracy_chart(run.records, run.baseline, directory / "speed_accuracy.png"))
    paths.append(stability_chart(run.kinematic_map, run.dynamics_map, directory / "stability_map.png"))
    paths.append(release_chart(run.releases, directory / "release_dynamics.png"))
    paths.append(fidelity_chart(run.fidelity["scenes"], directory / "fidelity.png"))
    paths.append(retractor_chart(run.retractor, GROUND.label, directory / "retractor.png"))
    return paths
