"""How far the headline figures of the configured design move over what the design does not fix.

The design is the structure file: its squares and their spacing, strip widths, connector
spacing, fold locations, release scheme and planning limits stay as configured. What varies
(input_ranges, each with where its range comes from) is what an as-built structure and its
materials leave open: the TRAC section, each square's hairpin placement about the configured
one, the mounting of the cords' attachment point, the cords' compliance, and every material
property (properties.PROPERTY_GUESSES).

Figures of one draw: the least clearance margin of the judged scheme along its steps (signed,
m; kinematics.clearance) and whether the scheme interferes (a margin below zero anywhere, or
flanges that do not fit the gap between the squares when flat: such a structure cannot lie flat
and is evaluated no further); the planner's choice for the drawn structure; and per release the
latch time at a fidelity level, or a stall. A release whose path jams
(kinematics.clearance.contact_progress) stalls at every level, whatever the level's dynamics
know of contact, and so does one that never latches. Each release starts from the state the
scheme puts before it, as if the earlier releases had completed.

A tornado moves one input at a time to each end of its range; a Monte-Carlo draws all at once
(uniform, or log-uniform where high/low >= properties.LOG_UNIFORM_RATIO). Latch spreads are over
the draws that latch; the stalls are counted beside them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Mapping

import numpy as np

from ..dynamics.levels import LEVEL_NAMES, REFERENCE, predict
from ..dynamics.properties import LOG_UNIFORM_RATIO, PROPERTY_GUESSES, PROTOTYPE, PrototypeProperties
from ..kinematics.clearance import CONTACT_SAMPLES, SequenceClearance, contact_progress, sequence_clearance
from ..kinematics.module import Module, scheme_from_groups
from ..kinematics.section import LongeronSection
from ..kinematics.strip import GeometryError
from ..kinematics.structure_file import module_from_parameters, parse_scheme
from deploy_ros.model.validation import is_finite_number
from ..planning.limits import PlanningLimits
from ..planning.placement_checks import ROUNDOFF_M, batten_moment_ratios
from ..planning.schemes import classify_schemes
from ..prediction.envelope import EnvelopeSettings


@dataclass(frozen=True)
class InputRange:
    """An input's plausible range about its nominal value and where the range comes from."""

    nominal: float
    low: float
    high: float
    source: str


FLANGE_ARC_TOLERANCE = 0.25
"""Half-width of the flange's developed length, relative to the configured one."""
FLANGE_ANGLE_TOLERANCE_RAD = 0.3
"""Half-width of the flange's subtended angle about the configured one."""
ATTACHMENT_MOUNTING_M = 0.01
"""Half-width of the attachment point's as-built height about the configured one."""
CORD_TOLERANCE_FACTOR = 2.0
"""How far the cords' stretch tolerance may lie below or above the configured one (a factor)."""


def hairpin_input(square: int) -> str:
    """The input naming square `square`'s (1-based) hairpin offset along its longeron (m, outward +)."""
    return f"hairpin_offset_square_{square}_m"


@dataclass(frozen=True)
class Design:
    """The configured design: the structure and planning parameters of a structure file, and the
    release scheme judged (groups of squares; default the structure file's release_scheme)."""

    structure: dict
    planning: dict
    groups: tuple[tuple[int, ...], ...] | None = None

    @cached_property
    def module(self) -> Module:
        """The structure as configured (validated: GeometryError if it cannot be built)."""
        return module_from_parameters(self.structure)

    @cached_property
    def scheme(self) -> tuple:
        if self.groups is not None:
            return scheme_from_groups(self.groups)
        n = self.module.n
        return parse_scheme(self.structure.get("release_scheme", "|".join(str(k) for k in range(1, n + 1))), n)

    def input_ranges(self) -> dict[str, InputRange]:
        """Every input the study varies: the as-built geometry and planning inputs, then the
        material properties."""
        section, tolerance = self.module.section, float(self.planning["cord_tolerance_m"])
        placement = float(self.planning["hairpin_placement_tolerance_m"])
        s, alpha = section.flange_arc_length_m, section.flange_subtended_angle_rad
        ranges = {
            "flange_arc_length_m": InputRange(
                s, s * (1 - FLANGE_ARC_TOLERANCE), s * (1 + FLANGE_ARC_TOLERANCE),
                f"TRAC flanges of 10 mm width and the web share: +-{100 * FLANGE_ARC_TOLERANCE:.0f} % of the "
                "structure file's"),
            "flange_subtended_angle_rad": InputRange(
                alpha, alpha - FLANGE_ANGLE_TOLERANCE_RAD, alpha + FLANGE_ANGLE_TOLERANCE_RAD,
                f"flange cross-section of TRAC longerons, 75-110 deg: +-{FLANGE_ANGLE_TOLERANCE_RAD} rad about the "
                "structure file's"),
            **{hairpin_input(k): InputRange(
                0.0, -placement, placement,
                f"square {k}'s hairpins placed by hand along the longeron about the configured fold location: "
                f"+-{placement * 1000:.0f} mm (planning.hairpin_placement_tolerance_m, nominal; "
                f"{placement / section.star_fold_arc_m:.1f} of the star fold's arc); outward +")
               for k in range(1, self.module.n + 1)},
            "attachment_offset_m": InputRange(0.0, -ATTACHMENT_MOUNTING_M, ATTACHMENT_MOUNTING_M,
                                              "height of O about the configured one: mounting on the central "
                                              "shaft to +-10 mm"),
            "cord_tolerance_m": InputRange(tolerance, tolerance / CORD_TOLERANCE_FACTOR,
                                           tolerance * CORD_TOLERANCE_FACTOR,
                                           "stretch a cord and its connectors take: no measured figure, x0.5..x2"),
        }
        properties = {name: InputRange(getattr(PROTOTYPE, name), low, high, source)
                      for name, (low, high, source) in PROPERTY_GUESSES.items()}
        return {**ranges, **properties}

    def as_built(self, values: Mapping[str, float]) -> Module | None:
        """The structure as built with the inputs of `values`: each constrained fold moved by its
        square's hairpin offset, O by the mounting offset, the drawn TRAC section; None if its
        flanges do not fit the gap between the squares when flat (it cannot lie flat)."""
        configured = self.module
        placed = replace(configured, attachment_height=configured.attachment_height + values["attachment_offset_m"],
                         squares=tuple(replace(sq, d_outer=sq.d_outer + values[hairpin_input(k + 1)])
                                       for k, sq in enumerate(configured.squares)))
        section = LongeronSection(values["flange_arc_length_m"], values["flange_subtended_angle_rad"])
        try:  # of a placed module's checks, only the flat fit depends on the section
            return replace(placed, section=section)
        except GeometryError:
            return None

    def limits(self, values: Mapping[str, float]) -> PlanningLimits:
        return PlanningLimits.from_parameters({**self.planning, "cord_tolerance_m": values["cord_tolerance_m"]})

    def nominal_values(self) -> dict[str, float]:
        return {name: spec.nominal for name, spec in self.input_ranges().items()}


def _properties(values: Mapping[str, float]) -> PrototypeProperties:
    return replace(PROTOTYPE, **{name: values[name] for name in PROPERTY_GUESSES})


def release_latches(module: Module, scheme, level: str, properties: PrototypeProperties,
                    clearance: SequenceClearance) -> list[float | None]:
    """Each release's latch time (s) at `level`, None for a stall: a release that jams on its path
    (contact_progress), at every level, or that never latches. `clearance` holds the scheme's
    margins at the contact search's samples: a step without a negative one cannot jam."""
    latches = []
    for step, prediction in enumerate(predict(level, module, scheme, properties)):
        latch = prediction.time_to_latch_s
        jammed = clearance.step_least(step) < 0 and contact_progress(module, scheme, step) is not None
        latches.append(latch if is_finite_number(latch) and not jammed else None)
    return latches


def evaluate(design: Design, values: Mapping[str, float], level: str, planner: bool = True) -> dict:
    """Every figure at one set of inputs: least_clearance_m (None: the structure cannot lie flat),
    interference, the largest batten moment ratio of the squares (placement_checks), per release
    latch_s_release_j (None: a stall or not evaluated) and stall_release_j (None: not evaluated),
    and with `planner` the planner's choice for the drawn structure."""
    module, releases = design.as_built(values), len(design.scheme)
    figures: dict = {"least_clearance_m": None, "interference": True, "batten_moment_ratio": None}
    if planner:
        figures["planner_choice"] = "cannot lie flat"
    if module is None:
        return {**figures, **{f"latch_s_release_{j + 1}": None for j in range(releases)},
                **{f"stall_release_{j + 1}": None for j in range(releases)}}
    properties = _properties(values)
    clearance = sequence_clearance(module, design.scheme, CONTACT_SAMPLES)
    latches = release_latches(module, design.scheme, level, properties, clearance)
    figures = {"least_clearance_m": clearance.least, "interference": clearance.least < -ROUNDOFF_M,
               "batten_moment_ratio": float(batten_moment_ratios(module, properties).max())}
    if planner:
        reports = classify_schemes(module, design.limits(values), properties)
        figures["planner_choice"] = next((r.text for r in reports if r.admissible), "none")
    return {**figures, **{f"latch_s_release_{j + 1}": t for j, t in enumerate(latches)},
            **{f"stall_release_{j + 1}": t is None for j, t in enumerate(latches)}}


def _draw(rng: np.random.Generator, spec: InputRange) -> float:
    if spec.low == spec.high:
        return spec.low
    if spec.low > 0 and spec.high / spec.low >= LOG_UNIFORM_RATIO:
        return float(math.exp(rng.uniform(math.log(spec.low), math.log(spec.high))))
    return float(rng.uniform(spec.low, spec.high))


def monte_carlo(design: Design, level: str, samples: int, seed: int, varied: tuple[str, ...] | None = None,
                planner: bool = True) -> list[dict]:
    """`samples` joint draws of the inputs `varied` (default all; the others nominal), seeded, evaluated."""
    ranges, nominal = design.input_ranges(), design.nominal_values()
    rng = np.random.default_rng(seed)
    return [evaluate(design, {**nominal, **{name: _draw(rng, ranges[name]) for name in (varied or ranges)}},
                     level, planner) for _ in range(samples)]


def _spread(values) -> dict:
    """min, 5th percentile, median, 95th percentile and max of `values` (None each if empty)."""
    values = np.asarray(values, dtype=float)
    quantiles = np.percentile(values, [0, 5, 50, 95, 100]) if values.size else [None] * 5
    return {key: None if q is None else float(q) for key, q in zip(("min", "p05", "median", "p95", "max"), quantiles)}


def interference(draws: list[dict]) -> dict:
    """The share of draws whose scheme interferes (those that cannot lie flat included), the draws
    and how many of them cannot lie flat."""
    return {"probability": sum(d["interference"] for d in draws) / len(draws), "draws": len(draws),
            "cannot_lie_flat": sum(d["least_clearance_m"] is None for d in draws)}


def release_bands(draws: list[dict], releases: int) -> list[dict]:
    """Per release: the latch spread (s) over the draws that latch, and the stalls among the draws
    that lie flat (their count and fraction)."""
    bands = []
    for j in range(1, releases + 1):
        latched = [d[f"latch_s_release_{j}"] for d in draws if d[f"stall_release_{j}"] is False]
        stalls = sum(d[f"stall_release_{j}"] is True for d in draws)
        evaluated = len(latched) + stalls
        bands.append({"release": j, **_spread(latched), "latched": len(latched), "stalls": stalls,
                      "stall_fraction": stalls / evaluated if evaluated else None})
    return bands


def run_study(design: Design, level: str = REFERENCE, samples: int = 200, seed: int = 0,
              varied: tuple[str, ...] | None = None) -> dict:
    """The nominal figures, the tornado (each input at its low and high end, the rest nominal)
    and the Monte-Carlo spread of `samples` joint draws, as a JSON-ready dict. `varied` names
    the inputs to vary (default all); the others stay nominal."""
    every = design.input_ranges()
    unknown = sorted(set(varied or ()) - set(every))
    if unknown:
        raise ValueError(f"unknown inputs {', '.join(unknown)}; choose from {', '.join(every)}")
    if level not in LEVEL_NAMES:
        raise ValueError(f"unknown level {level!r}; choose one of {', '.join(LEVEL_NAMES)}")
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    nominal_values = design.nominal_values()
    ranges = {name: every[name] for name in (varied or every)}
    nominal = evaluate(design, nominal_values, level)
    predicted = evaluate(design, nominal_values, "one-dof", planner=False)
    tornado = []
    for name, spec in ranges.items():
        ends = {end: evaluate(design, {**nominal_values, name: value}, level)
                for end, value in (("low", spec.low), ("high", spec.high))}
        tornado.append({"input": name, "low": spec.low, "high": spec.high, "nominal": spec.nominal,
                        "source": spec.source, "at_low": ends["low"], "at_high": ends["high"]})
    draws = monte_carlo(design, level, samples, seed, tuple(ranges))
    releases = len(design.scheme)
    bands = release_bands(draws, releases)
    spread = {**{key: {"nominal": nominal[key], **_spread([d[key] for d in draws if d[key] is not None])}
                 for key in ("least_clearance_m", "batten_moment_ratio")},
              **{f"latch_s_release_{band['release']}": {"nominal": nominal[f"latch_s_release_{band['release']}"], **band}
                 for band in bands}}
    choices = [d["planner_choice"] for d in draws]
    return {"level": level, "samples": samples, "seed": seed, "scheme": _scheme_text(design.scheme),
            "allowed_batten_moment_ratio": 1.0 / design.limits(nominal_values).batten_moment_safety_factor,
            "nominal": nominal, "predictor_one_dof_nominal": predicted,
            "inputs": {k: vars(v) for k, v in ranges.items()}, "tornado": tornado, "monte_carlo": spread,
            "interference": interference(draws),
            "planner_choice": {c: choices.count(c) / len(choices) for c in sorted(set(choices))}, "draws": draws,
            "envelope_factors": envelope_factors(spread, predicted, releases)}


def _scheme_text(scheme) -> str:
    return "|".join(",".join(str(k) for k in sorted(step.squares)) for step in scheme)


def envelope_factors(spread: Mapping[str, dict], predicted: Mapping, releases: int) -> list[dict]:
    """Per release: the Monte-Carlo's 5th and 95th percentile latch over the predictor's
    nominal one-DOF latch, the factors the monitor's envelope could take instead of x0.5..x2
    (None where the nominal release stalls or no draw latches)."""
    rows = []
    for j in range(1, releases + 1):
        row, latch = spread[f"latch_s_release_{j}"], predicted[f"latch_s_release_{j}"]
        known = latch is not None and row["p05"] is not None
        rows.append({"release": j, "predicted_latch_s": latch,
                     "fastest": row["p05"] / latch if known else None,
                     "slowest": row["p95"] / latch if known else None})
    return rows


def envelope_settings(study: dict, base: EnvelopeSettings = EnvelopeSettings()) -> EnvelopeSettings:
    """`base` with each release's latch factors from the study's 5-95 % latch-time spread over
    the predictor's nominal latch: the envelope derived from the inputs' ranges, not declared."""
    missing = [row["release"] for row in study["envelope_factors"] if row["fastest"] is None]
    if missing:
        raise ValueError(f"release {', '.join(map(str, missing))} stalls at nominal inputs or in every draw: "
                         "no latch factors to derive")
    return replace(base, latch_factors=tuple((row["fastest"], row["slowest"]) for row in study["envelope_factors"]))


def _cells(values) -> str:
    return " ".join("        -" if v is None else f"{v:9.4g}" for v in values)


def summary(study: dict) -> str:
    """The study as text: each figure's nominal and spread, stalls and interference, the planner's
    choices, the largest movers, the envelope factors."""
    spread, inter = study["monte_carlo"], study["interference"]
    lines = [f"scheme {study['scheme']}; latch times at level {study['level']}; {study['samples']} Monte-Carlo "
             f"draws (seed {study['seed']})",
             f"{'figure':26} {'nominal':>9} {'p05':>9} {'median':>9} {'p95':>9} {'min':>9} {'max':>9}  stalls"]
    for key, row in spread.items():
        stalls = ("" if row.get("stall_fraction") is None else
                  f"  {row['stalls']} ({100 * row['stall_fraction']:.0f} %)")
        lines.append(f"{key:26} " + _cells(row[k] for k in ("nominal", "p05", "median", "p95", "min", "max")) + stalls)
    batten = [d["batten_moment_ratio"] for d in study["draws"] if d["batten_moment_ratio"] is not None]
    above = sum(ratio > study["allowed_batten_moment_ratio"] for ratio in batten)
    lines.append(f"batten moment above the allowed {study['allowed_batten_moment_ratio']:.2f} of the peak fold moment "
                 f"in {above} of the {len(batten)} draws that lie flat")
    lines.append(f"interference: {100 * inter['probability']:.0f} % of {inter['draws']} draws"
                 + (f" ({inter['cannot_lie_flat']} cannot lie flat: flanges wider than the gap)"
                    if inter["cannot_lie_flat"] else ""))
    lines.append("planner's choice: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in study["planner_choice"].items()))
    lines.append("largest movers (tornado, |high - low|; a stall or a structure that cannot lie flat: -):")
    for key in spread:
        top = sorted(study["tornado"], key=lambda r: -tornado_movement(r, key))[:3]
        lines.append(f"  {key:26} " + "; ".join(f"{r['input']} {_value(r['at_low'][key])}..{_value(r['at_high'][key])}"
                                              for r in top))
    for row in study["envelope_factors"]:
        if row["fastest"] is None:
            lines.append(f"release {row['release']}: no envelope factors (it stalls at nominal inputs or always)")
        else:
            lines.append(f"release {row['release']}: predictor's one-DOF latch {row['predicted_latch_s']:.3f} s; "
                         f"5-95 % spread x{row['fastest']:.2f}..x{row['slowest']:.2f} of it (declared envelope x0.5..x2)")
    return "\n".join(lines)


def _value(value) -> str:
    return "-" if value is None else f"{value:.4g}"


def tornado_movement(row: dict, key: str) -> float:
    """How far an input moves a figure between its ends; a stall at one end but not both moves it most."""
    low, high = row["at_low"][key], row["at_high"][key]
    if low is None or high is None:
        return 0.0 if low is high else math.inf
    return abs(high - low)


PLAN_DRAWS = 48
"""Draws `deploy-ros plan` makes of the inputs: some 50 ms each on the default structure (one-DOF
latch times), 2.4 s of the 3.6 s a plan takes, and a probability to within about 7 %."""
PLAN_SEED = 0
PLAN_LEVEL = "one-dof"
"""The cheapest level with dynamics, for the plan's time; the predictor streams the level
config/scenes.yaml gives it (the reference in flight), whose release 2 latches later."""


def plan_uncertainty(design: Design, draws: int = PLAN_DRAWS, seed: int = PLAN_SEED) -> dict:
    """What the planner reports beside its verdict on the judged scheme at the configured placement:
    the probability of interference over the input ranges with its draw count and seed, how many of
    the draws cannot lie flat, and per release the latch band (one-DOF) and the stalls."""
    runs = monte_carlo(design, PLAN_LEVEL, draws, seed, planner=False)
    share = interference(runs)
    return {"interference_probability": share["probability"], "interference_draws": share["draws"],
            "interference_seed": seed, "cannot_lie_flat_draws": share["cannot_lie_flat"],
            "latch_level": PLAN_LEVEL, "latch_bands": release_bands(runs, len(design.scheme))}
