"""How far the headline figures move over the plausible range of every nominal input.

Inputs: the structure file's nominal geometry and planning limits (GEOMETRY_RANGES, each with
where its range comes from) and every material property (properties.PROPERTY_GUESSES).
Figures: h/b at the centre fold (every fold at the strip centre, the worst envelope), the
radial space square 1 lacks at its flanges at the end of its release (flange_clearance), the
planner's choice (planning.schemes.classify_schemes as a black box) and each release's latch
time at a chosen fidelity level, next to the predictor's one-DOF prediction at nominal inputs.
A tornado moves one input at a time to each end of its range; a Monte-Carlo draws all at once
(uniform, or log-uniform where high/low >= properties.LOG_UNIFORM_RATIO).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np

from ..dynamics.levels import LEVEL_NAMES, REFERENCE, predict
from ..dynamics.properties import LOG_UNIFORM_RATIO, PROPERTY_GUESSES, PROTOTYPE, PrototypeProperties
from ..kinematics.analysis import max_height_ratio, with_fold_location
from ..kinematics.structure_file import module_from_parameters, parse_scheme
from ..kinematics.module import Module
from ..planning.limits import PlanningLimits
from ..planning.placement import flange_clearance, tip_placement
from ..planning.schemes import classify_schemes
from ..prediction.envelope import EnvelopeSettings


@dataclass(frozen=True)
class InputRange:
    """A nominal input's plausible range and where the guess comes from."""

    nominal: float
    low: float
    high: float
    source: str


GEOMETRY_RANGES: Mapping[str, InputRange] = {
    "strip_width_m": InputRange(0.2, 0.15, 0.25, "nominal b; the paper gives none for the prototype: +-25%"),
    "square_gap_m": InputRange(0.0, 0.0, 0.02, "radial gap between nested squares: contiguous loops nominal; "
                                               "20 mm is where square 1's flange stall disappears"),
    "fold_location": InputRange(1.0, 0.95, 1.0, "hairpin placement: the planner's tip placement, placed by hand "
                                               "to within ~20 mm of L2/2 on the outer square"),
    "joint_spacing_m": InputRange(0.02, 0.01, 0.04, "connector spacing j_s: nominal, connectors close together"),
    "attachment_offset_m": InputRange(0.0, -0.01, 0.01, "height of O above the folded top (h/b = 1 design): "
                                                       "mounting on the central shaft to +-10 mm"),
    "flange_width_m": InputRange(0.01, 0.008, 0.012, "TRAC flange width: 10 mm nominal, +-20%"),
    "cord_tolerance_m": InputRange(0.01, 0.005, 0.02, "stretch a cord and its connectors take: no measured figure"),
    "envelope_height_m": InputRange(0.3, 0.25, 0.35, "mechanism clearance: a design value, +-50 mm"),
}
"""Geometry and planning inputs of the structure file, varied by the study."""


def input_ranges() -> dict[str, InputRange]:
    """Every input the study varies: geometry and planning, then the material properties."""
    properties = {name: InputRange(getattr(PROTOTYPE, name), low, high, source)
                  for name, (low, high, source) in PROPERTY_GUESSES.items()}
    return {**GEOMETRY_RANGES, **properties}


@dataclass(frozen=True)
class Design:
    """The study's nominal design: the structure and planning parameters of a structure file."""

    structure: dict
    planning: dict

    def module(self, values: Mapping[str, float]) -> tuple[Module, tuple]:
        """(module, scheme) with the geometry inputs of `values`: every square of width b, the
        squares nested outward from the outer one's L1 with the gap between them."""
        params = dict(self.structure)
        n = len(params["longer_longeron_m"])
        b, gap = values["strip_width_m"], values["square_gap_m"]
        outer = float(params["longer_longeron_m"][-1])
        params["longer_longeron_m"] = [outer - 2 * (n - 1 - k) * (b + gap) for k in range(n)]
        params["strip_width_m"] = [b] * n
        params["fold_location"] = [values["fold_location"]] * n
        params["joint_spacing_m"] = values["joint_spacing_m"]
        params["attachment_height_m"] = b + values["attachment_offset_m"]
        module = module_from_parameters(params)
        return module, parse_scheme(params["release_scheme"], module.n)

    def limits(self, values: Mapping[str, float]) -> PlanningLimits:
        return PlanningLimits.from_parameters({**self.planning, **{k: values[k] for k in
                                                                   ("flange_width_m", "cord_tolerance_m", "envelope_height_m")}})


def _properties(values: Mapping[str, float]) -> PrototypeProperties:
    return replace(PROTOTYPE, **{name: values[name] for name in PROPERTY_GUESSES})


def evaluate(design: Design, values: Mapping[str, float], level: str) -> dict:
    """Every headline figure at one set of inputs; latch times (s) per release at `level`."""
    module, scheme = design.module(values)
    limits = design.limits(values)
    placed = tip_placement(module)
    groups = [sorted(step.squares) for step in scheme]
    stall = [f.shortfall_m for f in flange_clearance(placed, groups, limits.flange_width_m) if f.square == 1]
    reports = classify_schemes(placed, limits)
    chosen = next((r.text for r in reports if r.admissible), "none")
    latch = [step.time_to_latch_s for step in predict(level, module, scheme, _properties(values))]
    return {"h_over_b_centre_fold": max_height_ratio(with_fold_location(module, 0.0), scheme),
            "square1_flange_stall_m": stall[0] if stall else 0.0,
            "planner_choice": chosen,
            **{f"latch_s_release_{j + 1}": t for j, t in enumerate(latch)}}


def _draw(rng: np.random.Generator, spec: InputRange) -> float:
    if spec.low == spec.high:
        return spec.low
    if spec.low > 0 and spec.high / spec.low >= LOG_UNIFORM_RATIO:
        return float(math.exp(rng.uniform(math.log(spec.low), math.log(spec.high))))
    return float(rng.uniform(spec.low, spec.high))


def run_study(design: Design, level: str = REFERENCE, samples: int = 200, seed: int = 0,
              varied: tuple[str, ...] | None = None) -> dict:
    """The nominal figures, the tornado (each input at its low and high end, the rest nominal)
    and the Monte-Carlo spread of `samples` joint draws, as a JSON-ready dict. `varied` names
    the inputs to vary (default all); the others stay nominal."""
    every = input_ranges()
    unknown = sorted(set(varied or ()) - set(every))
    if unknown:
        raise ValueError(f"unknown inputs {', '.join(unknown)}; choose from {', '.join(every)}")
    if level not in LEVEL_NAMES:
        raise ValueError(f"unknown level {level!r}; choose one of {', '.join(LEVEL_NAMES)}")
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    nominal_values = {name: spec.nominal for name, spec in every.items()}
    ranges = {name: every[name] for name in (varied or every)}
    nominal = evaluate(design, nominal_values, level)
    predicted = evaluate(design, nominal_values, "one-dof")
    tornado = []
    for name, spec in ranges.items():
        ends = {end: evaluate(design, {**nominal_values, name: value}, level)
                for end, value in (("low", spec.low), ("high", spec.high))}
        tornado.append({"input": name, "low": spec.low, "high": spec.high, "nominal": spec.nominal,
                        "source": spec.source, "at_low": ends["low"], "at_high": ends["high"]})
    rng = np.random.default_rng(seed)
    draws = [evaluate(design, {**nominal_values, **{name: _draw(rng, spec) for name, spec in ranges.items()}}, level)
             for _ in range(samples)]
    figures = [key for key, value in nominal.items() if isinstance(value, float)]
    spread = {}
    for key in figures:
        values = np.array([d[key] for d in draws])
        finite = values[np.isfinite(values)]
        spread[key] = {"nominal": nominal[key], "min": float(finite.min()) if finite.size else None,
                       "p05": float(np.percentile(finite, 5)) if finite.size else None,
                       "median": float(np.median(finite)) if finite.size else None,
                       "p95": float(np.percentile(finite, 95)) if finite.size else None,
                       "max": float(finite.max()) if finite.size else None,
                       "not_finite": int(values.size - finite.size)}
    choices = [d["planner_choice"] for d in draws]
    return {"level": level, "samples": samples, "seed": seed, "nominal": nominal,
            "predictor_one_dof_nominal": predicted, "inputs": {k: vars(v) for k, v in ranges.items()},
            "tornado": tornado, "monte_carlo": spread,
            "planner_choice": {c: choices.count(c) / len(choices) for c in sorted(set(choices))}, "draws": draws,
            "envelope_factors": envelope_factors(spread, predicted)}


def envelope_factors(spread: Mapping[str, dict], predicted: Mapping[str, float]) -> list[dict]:
    """Per release: the Monte-Carlo's 5th and 95th percentile latch over the predictor's
    nominal one-DOF latch, the factors the monitor's envelope could take instead of x0.5..x2."""
    rows = []
    for j in range(1, 1 + sum(1 for key in spread if key.startswith("latch_s_release_"))):
        key = f"latch_s_release_{j}"
        row = spread[key]
        rows.append({"release": j, "predicted_latch_s": predicted[key],
                     "fastest": row["p05"] / predicted[key] if row["p05"] is not None else None,
                     "slowest": row["p95"] / predicted[key] if row["p95"] is not None else None})
    return rows


def envelope_settings(study: dict, base: EnvelopeSettings = EnvelopeSettings()) -> EnvelopeSettings:
    """`base` with each release's latch factors from the study's 5-95 % latch-time spread over
    the predictor's nominal latch: the envelope derived from the inputs' ranges, not declared."""
    return replace(base, latch_factors=tuple((row["fastest"], row["slowest"]) for row in study["envelope_factors"]))


def summary(study: dict) -> str:
    """The study as text: each figure's nominal and spread, the planner's choices, the envelope factors."""
    lines = [f"latch times at level {study['level']}; {study['samples']} Monte-Carlo draws (seed {study['seed']})",
             f"{'figure':26} {'nominal':>9} {'p05':>9} {'median':>9} {'p95':>9} {'min':>9} {'max':>9}"]
    for key, row in study["monte_carlo"].items():
        cells = [row[k] for k in ("nominal", "p05", "median", "p95", "min", "max")]
        lines.append(f"{key:26} " + " ".join("        -" if v is None else f"{v:9.4g}" for v in cells))
    lines.append("planner's choice: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in study["planner_choice"].items()))
    lines.append("largest movers (tornado, |high - low|):")
    for key in study["monte_carlo"]:
        top = sorted(study["tornado"], key=lambda r: -abs(r["at_high"][key] - r["at_low"][key]))[:3]
        lines.append(f"  {key:26} " + "; ".join(f"{r['input']} {r['at_low'][key]:.4g}..{r['at_high'][key]:.4g}"
                                              for r in top))
    for row in study["envelope_factors"]:
        lines.append(f"release {row['release']}: predictor's one-DOF latch {row['predicted_latch_s']:.3f} s; "
                     f"5-95 % spread x{row['fastest']:.2f}..x{row['slowest']:.2f} of it (declared envelope x0.5..x2)")
    return "\n".join(lines)
