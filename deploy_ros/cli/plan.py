"""`deploy-ros plan CONFIG`: classify release schemes, place hairpins, write the chosen sequence."""
from __future__ import annotations

import json
from pathlib import Path

from deploy_ros.cli import InputError
from deploy_ros.kinematics.structure_file import module_from_parameters, parse_scheme, structure_section
from deploy_ros.kinematics.strip import GeometryError
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.planning.placement import flange_clearance, search_placement, tip_placement
from deploy_ros.planning.schemes import classify_schemes, evaluate_scheme
from deploy_ros.planning.sequence_file import PlanningSettingMissing, sequence_mapping
from deploy_ros.sequencing.sequence import SequenceError, write_sequence

EXIT_INADMISSIBLE = 1


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "plan", help="classify release schemes and write the chosen deployment sequence",
        description="Enumerate release schemes with the kinematic module model, place the hairpins, "
                    "check flange clearance and write the chosen sequence file (checksummed).")
    parser.add_argument("config", type=Path, help="structure parameter file (e.g. config/prototype_1p7m.yaml)")
    parser.add_argument("--scheme", help='evaluate one scheme, e.g. "1|2,3" (squares from the innermost, 1)')
    parser.add_argument("--out", type=Path, default=Path("deploy_sequence.yaml"),
                        help="sequence file to write (default ./deploy_sequence.yaml)")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.add_argument("--search", action="store_true",
                        help="search the second hairpin set's fold location and the gap between squares for "
                             "flange clearance along the chosen scheme (a few seconds)")
    parser.add_argument("--charts", type=Path, metavar="DIR",
                        help="with --search: write placement_search.png and clearance_along_sequence.png into DIR")
    parser.set_defaults(func=run)


def _load(path: Path):
    try:
        params = structure_section(path)
        module = tip_placement(module_from_parameters(params["structure"]))
        limits = PlanningLimits.from_parameters(params.get("planning", {}))
    except GeometryError as error:
        raise InputError("CONFIG", str(error)) from None
    return module, limits, params.get("planning", {})


def _clearance_json(module, groups, limits) -> list[dict]:
    return [{"step": f.step, "square": f.square, "neighbour": f.neighbour,
             "shortfall_m": f.shortfall_m, "fix": f.fix}
            for f in flange_clearance(module, groups, limits.flange_width_m)]


def run(args) -> int:
    module, limits, planning = _load(args.config)
    placement = [sq.d_outer for sq in module.squares]
    if args.scheme is not None:
        try:
            groups = tuple(tuple(step.full) for step in parse_scheme(args.scheme, module.n))
            report = evaluate_scheme(module, groups, limits)
        except GeometryError as error:
            raise InputError("--scheme", str(error)) from None
        if args.json:
            print(json.dumps({"schemes": [report.as_json()], "chosen": report.text if report.admissible else None,
                              "placement_m": placement, "clearance": _clearance_json(module, report.groups, limits)}))
        else:
            _print_table([report])
            for line in report.violations:
                print(f"  violated: {line}")
        return 0 if report.admissible else EXIT_INADMISSIBLE
    reports = classify_schemes(module, limits)
    chosen = next((r for r in reports if r.admissible), None)
    result = {"schemes": [r.as_json() for r in reports], "chosen": chosen.text if chosen else None,
              "placement_m": placement,
              "clearance": _clearance_json(module, chosen.groups, limits) if chosen else []}
    if args.search and chosen and len(chosen.groups) > 1:
        result["search"] = _search(module, chosen.groups, limits, args.charts)
    if chosen:
        try:
            mapping = sequence_mapping(chosen.groups, planning)
        except PlanningSettingMissing as error:
            raise InputError("CONFIG", str(error)) from None
        try:
            write_sequence(args.out, mapping)
        except (SequenceError, OSError) as error:
            raise InputError("--out", str(error)) from None
        result["sequence_file"] = str(args.out)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"hairpin placement (fold distance from strip centre, m): {', '.join(f'{d:.4f}' for d in placement)}")
        _print_table(reports)
        print(f"chosen: {result['chosen'] or 'none admissible'}"
              + (f" -> {args.out}" if chosen else ""))
        for finding in result["clearance"]:
            print(f"flange clearance: squares {finding['square']} and {finding['neighbour']} come "
                  f"{finding['shortfall_m'] * 1000:.1f} mm closer than the flange width in step {finding['step']}; "
                  f"{finding['fix']}")
        if "search" in result:
            _print_search(result["search"])
    return 0 if chosen else EXIT_INADMISSIBLE


def _search(module, groups, limits, charts) -> dict:
    search = search_placement(module, groups, limits)
    fix = search.smallest_fix()
    result = {"hairpin_set": search.hairpin_set, "gaps_m": search.gaps_m.tolist(),
              "fractions": search.fractions.tolist(), "margin_m": search.margin_m.tolist(),
              "cords_ok": search.cords_ok.tolist(), "cord_spare_m": search.cord_spare_m.tolist(),
              "least_fraction": [search.least_fraction(g) for g in range(search.gaps_m.size)],
              "smallest_fix": None if fix is None else dict(zip(("gap_m", "fraction", "margin_m"), fix))}
    if charts is not None:
        from deploy_ros.plotting.planning_charts import write_search_charts  # matplotlib on demand

        try:
            result["charts"] = [str(p) for p in write_search_charts(module, search, limits, charts)]
        except OSError as error:
            raise InputError("--charts", str(error)) from None
    return result


def _print_search(search: dict) -> None:
    print(f"search of hairpin set {search['hairpin_set']}'s fold location (of L2/2) and the gap between squares:")
    for gap, least in zip(search["gaps_m"], search["least_fraction"]):
        region = f"fold location >= {least:.2f}" if least is not None else "no admissible placement"
        print(f"  gap {gap * 1000:5.1f} mm: {region}")
    fix = search["smallest_fix"]
    print("  no searched placement is admissible" if fix is None else
          f"  smallest fix: gap {fix['gap_m'] * 1000:.1f} mm with the set at {fix['fraction']:.2f}: "
          f"least flange margin {fix['margin_m'] * 1000:.1f} mm")
    for path in search.get("charts", []):
        print(f"  chart: {path}")


def _print_table(reports) -> None:
    print(f"{'scheme':<10} {'ok':<3} {'OD margin mm':>12} {'j_d margin mm':>13} {'spare mm':>8} {'max h mm':>9}  "
          "reasons (physical: model numbers; policy: design choice)")
    for r in reports:
        reasons = [f"physical: {v}" for v in r.violations] + [f"policy: {v}" for v in r.policy]
        if r.overstretch_below_hb > 0 and any("centre cord" in v for v in r.violations):
            reasons.append(f"note: OD would overstretch its cord beyond tolerance only with O below "
                           f"h/b = {r.overstretch_below_hb:.2f}")
        print(f"{r.text:<10} {'yes' if r.admissible else 'no':<3} {r.od_margin_m * 1000:12.1f} "
              f"{r.jd_margin_m * 1000:13.1f} {r.cord_spare_m * 1000:8.1f} {r.max_height_m * 1000:9.1f}  "
              f"{'; '.join(reasons)}")
