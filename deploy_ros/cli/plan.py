"""`deploy-ros plan CONFIG`: classify release schemes, place hairpins, write the chosen sequence."""
from __future__ import annotations

import json
from pathlib import Path

from deploy_ros.benchmark.sensitivity import PLAN_DRAWS, Design, plan_uncertainty
from deploy_ros.cli import InputError
from deploy_ros.kinematics.structure_file import module_from_parameters, parse_scheme, structure_section
from deploy_ros.kinematics.strip import GeometryError
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.planning.placement import fold_fraction, search_placement
from deploy_ros.planning.schemes import classify_schemes, evaluate_scheme
from deploy_ros.planning.sequence_file import PlanningSettingMissing, sequence_mapping
from deploy_ros.sequencing.sequence import SequenceError, write_sequence

EXIT_INADMISSIBLE = 1


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "plan", help="classify release schemes and write the chosen deployment sequence",
        description="Enumerate release schemes with the kinematic module model, check flange clearance and "
                    "batten moments at the structure's hairpin placement, and write the chosen sequence file "
                    "(checksummed). Exit 1, writing nothing, when no scheme passes.")
    parser.add_argument("config", type=Path, help="structure parameter file (e.g. config/prototype_1p7m.yaml)")
    parser.add_argument("--scheme", help='evaluate one scheme, e.g. "1|2,3" (squares from the innermost, 1)')
    parser.add_argument("--out", type=Path, default=Path("deploy_sequence.yaml"),
                        help="sequence file to write (default ./deploy_sequence.yaml)")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.add_argument("--draws", type=int, default=PLAN_DRAWS,
                        help=f"draws over the uncertain inputs' ranges for the interference probability and the "
                             f"latch bands (default {PLAN_DRAWS}; 0 leaves them out, for a verdict in seconds)")
    parser.add_argument("--search", action="store_true",
                        help="move the second hairpin set outward, beyond the L2 tips if need be, and trade "
                             "clearance margin against batten moment (a few seconds)")
    parser.add_argument("--charts", type=Path, metavar="DIR",
                        help="with --search: write placement_search.png and clearance_along_sequence.png into DIR")
    parser.set_defaults(func=run)


def _load(path: Path):
    try:
        params = structure_section(path)
        module = module_from_parameters(params["structure"])
        limits = PlanningLimits.from_parameters(params.get("planning", {}))
        scheme = parse_scheme(params["structure"].get("release_scheme", "|".join(str(k) for k in range(1, module.n + 1))),
                              module.n)
    except GeometryError as error:
        raise InputError("CONFIG", str(error)) from None
    return module, limits, params, tuple(tuple(step.full) for step in scheme)


def run(args) -> int:
    if args.draws < 0:
        raise InputError("--draws", f"{args.draws} draws: give 0 or more")
    module, limits, params, configured = _load(args.config)
    planning = params.get("planning", {})
    placement = [sq.d_outer for sq in module.squares]
    if args.scheme is not None:
        try:
            groups = tuple(tuple(step.full) for step in parse_scheme(args.scheme, module.n))
            reports = [evaluate_scheme(module, groups, limits)]
        except GeometryError as error:
            raise InputError("--scheme", str(error)) from None
    else:
        reports = classify_schemes(module, limits)
    chosen = next((r for r in reports if r.admissible), None)
    judged = chosen or (reports[0] if args.scheme is not None else
                        next((r for r in reports if r.groups == tuple(tuple(sorted(g)) for g in configured)), reports[0]))
    result = {"schemes": [r.as_json() for r in reports], "chosen": chosen.text if chosen else None,
              "placement_m": placement, "fold_location": [fold_fraction(sq) for sq in module.squares],
              "clearance": judged.placement.entries(),
              "batten_moment_ratio": judged.placement.batten_moment_ratio.tolist(),
              "allowed_batten_moment_ratio": judged.placement.allowed_ratio}
    if chosen is None:
        result["reason"] = (f"no release scheme passes; scheme {judged.text}: " + "; ".join(judged.violations + judged.policy))
    try:
        if args.draws:
            result.update(plan_uncertainty(Design(params["structure"], planning, judged.groups), draws=args.draws))
    except GeometryError as error:  # a hairpin's placement range reaches past its strip-cord connector
        raise InputError("CONFIG", str(error)) from None
    if args.search and len(judged.groups) > 1:
        result["search"] = _search(module, judged.groups, limits, args.charts)
    if chosen and args.scheme is None:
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
        _print(result, reports, args.out)
    return 0 if chosen else EXIT_INADMISSIBLE


def _print(result: dict, reports, out: Path) -> None:
    print("hairpin placement (fold distance from strip centre, m): "
          + ", ".join(f"{d:.4f} ({f:.4f} of L2/2)" for d, f in zip(result["placement_m"], result["fold_location"])))
    _print_table(reports)
    if result["chosen"]:
        print(f"chosen: {result['chosen']}" + (f" -> {out}" if "sequence_file" in result else ""))
    else:
        print(f"no sequence written: {result['reason']}")
    least = min(result["clearance"], key=lambda row: row["margin_m"])
    print(f"least flange clearance: {least['margin_m'] * 1000:.1f} mm (squares {least['squares'][0]} and "
          f"{least['squares'][1]}, step {least['step']}); batten moment / peak fold moment per square: "
          + ", ".join(f"{r:.2f}" for r in result["batten_moment_ratio"])
          + f" (allowed {result['allowed_batten_moment_ratio']:.2f})")
    if "latch_bands" in result:
        _print_uncertainty(result)
    if "search" in result:
        _print_search(result["search"])


def _print_uncertainty(result: dict) -> None:
    flat = result["cannot_lie_flat_draws"]
    share = 100 * result["interference_probability"]
    print(f"over the uncertain inputs' ranges (those of deploy-ros sensitivity; {result['interference_draws']} draws, "
          f"seed {result['interference_seed']}): interference probability {share:.0f} %"
          + (f" ({flat} draws cannot lie flat: flanges wider than the gap)" if flat else ""))
    for band in result["latch_bands"]:
        spread = ("no draw latches" if band["median"] is None else
                  f"{band['p05']:.3f}-{band['p95']:.3f} s (5-95 %, median {band['median']:.3f} s) over the "
                  f"{band['latched']} draws that latch")
        stalls = ("" if band["stall_fraction"] is None else
                  f"; stalls {band['stalls']} ({100 * band['stall_fraction']:.0f} %)")
        print(f"  release {band['release']} latch ({result['latch_level']}): {spread}{stalls}")


def _search(module, groups, limits, charts) -> dict:
    search = search_placement(module, groups, limits)
    result = {"hairpin_set": search.hairpin_set, "fractions": search.fractions.tolist(),
              "margin_m": search.margin_m.tolist(), "batten_moment_ratio": search.ratio.tolist(),
              "others_ok": search.others_ok.tolist(), "allowed_ratio": search.allowed_ratio,
              "configured_fraction": search.configured_fraction, "relocation": search.relocation()}
    if charts is not None:
        from deploy_ros.plotting.planning_charts import write_search_charts  # matplotlib on demand

        try:
            result["charts"] = [str(p) for p in write_search_charts(module, search, charts)]
        except OSError as error:
            raise InputError("--charts", str(error)) from None
    return result


def _print_search(search: dict) -> None:
    relocation = search["relocation"]
    print(f"search of hairpin set {search['hairpin_set']}'s fold location (of L2/2, configured "
          f"{search['configured_fraction']:.4f}) from {search['fractions'][0]:.4f} to {search['fractions'][-1]:.4f}:")
    if relocation["fraction"] is None:
        print(f"  no fold location clears (best margin {relocation['margin_m'] * 1000:.1f} mm)")
    else:
        verdict = "acceptable" if relocation["acceptable"] else "NOT acceptable: the battens' moment exceeds the allowed"
        print(f"  relocation: {relocation['fraction']:.4f}, clearance {relocation['margin_m'] * 1000:.1f} mm, batten "
              "moment / peak fold moment " + ", ".join(f"{r:.2f}" for r in relocation["batten_moment_ratio"])
              + f" (allowed {search['allowed_ratio']:.2f}): {verdict}")
    for path in search.get("charts", []):
        print(f"  chart: {path}")


def _print_table(reports) -> None:
    print(f"{'scheme':<10} {'ok':<3} {'OD margin mm':>12} {'j_d margin mm':>13} {'spare mm':>8} {'max h mm':>9} "
          f"{'clear mm':>8}  reasons (physical: model numbers; policy: design choice)")
    for r in reports:
        reasons = [f"physical: {v}" for v in r.violations] + [f"policy: {v}" for v in r.policy]
        if r.overstretch_below_hb > 0 and any("centre cord" in v for v in r.violations):
            reasons.append(f"note: OD would overstretch its cord beyond tolerance only with O below "
                           f"h/b = {r.overstretch_below_hb:.2f}")
        print(f"{r.text:<10} {'yes' if r.admissible else 'no':<3} {r.od_margin_m * 1000:12.1f} "
              f"{r.jd_margin_m * 1000:13.1f} {r.cord_spare_m * 1000:8.1f} {r.max_height_m * 1000:9.1f} "
              f"{r.placement.least_margin_m * 1000:8.1f}  {'; '.join(reasons)}")
