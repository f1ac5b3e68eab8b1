"""How far the headline figures of the configured design move over what the design does not fix.

The design is the structure file: its squares and their spacing, strip widths, connector
spacing, fold locations, release scheme and planning limits stay as configured. What varies
(input_ranges, each with where its range comes from) is what an as-built structure and its
materials leave open: the TRAC section, each square's hairpin placement about the configured
one, the mounting of the cords' attachment point, the cords' compliance, every material
property (properties.PROPERTY_GUESSES) and, for a ground test, the gravity offload, the drag
and the retractor (its folded tension over the paper's "less than 4 N", its flat tension a
share of that: a spring retractor relaxes as it reels the cord in).

Figures of one draw: the least clearance margin of the judged scheme along its steps (signed,
m; kinematics.clearance) and whether the scheme interferes (a margin below zero anywhere, or
flanges that do not fit the gap between the squares when flat: such a structure cannot lie flat
and is evaluated no further); the largest batten moment ratio; the planner's choice for the
drawn structure; and per release, in every study scene (an environment and the level the scene
table gives its envelope: StudyScene), the outcome: a latch time, a stall, or a path that is
invalid under the retractor's pull (dynamics.pull: the latch time is then not a prediction). A
release whose path jams (kinematics.clearance.contact_progress) stalls at every level, whatever
the level's dynamics know of contact, and so does one that never latches. Each release starts
from the state the scheme puts before it, as if the earlier releases had completed.

A tornado moves one input at a time to each end of its range; a Monte-Carlo draws all at once
(uniform, or log-uniform where high/low >= properties.LOG_UNIFORM_RATIO). Latch spreads are over
the draws that latch; stalls and invalid paths are counted beside them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Mapping

import numpy as np

from ..dynamics.environment import FLIGHT, GROUND, Environment
from ..dynamics.levels import ONE_DOF, check_level, predict_step
from ..dynamics.properties import LOG_UNIFORM_RATIO, PROPERTY_GUESSES, PROTOTYPE, PrototypeProperties
from ..dynamics.scenes import Scene, scene_for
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
RETRACTOR_RELAXATION = "retractor_relaxation"
"""The input giving the retractor's flat tension as a share of its folded one (in place of the
flat tension's own range: a spring retractor's tension falls as it reels the cord in)."""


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
                      for name, (low, high, source) in PROPERTY_GUESSES.items() if name != "retractor_tension_flat_n"}
        properties[RETRACTOR_RELAXATION] = InputRange(
            PROTOTYPE.retractor_tension_flat_n / PROTOTYPE.retractor_tension_star_n, 0.0, 1.0,
            "the retractor's tension at flat over its folded tension: a spring retractor relaxes as it reels the cord "
            "in (dynamics.properties), from slack at flat (0) to a constant-force one (1); the paper gives only "
            "'less than 4 N'")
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
    drawn = {name: values[name] for name in PROPERTY_GUESSES if name in values}
    drawn["retractor_tension_flat_n"] = values[RETRACTOR_RELAXATION] * values["retractor_tension_star_n"]
    return replace(PROTOTYPE, **drawn)


@dataclass(frozen=True)
class StudyScene:
    """Where a study takes its latch times: an environment and the level, the one the scene table
    gives the monitor's envelope there (`scene`, its name) unless a level was asked for; `scene`
    None: a level chosen without the table."""

    environment: Environment
    level: str
    scene: str | None

    @property
    def label(self) -> str:
        return self.environment.label


def study_scenes(scenes: list[Scene] | None = None, level: str | None = None) -> list[StudyScene]:
    """Flight, a ground test, and the ground test with the retractor slack, each at the level the
    scene table (`scenes`; default config/scenes.yaml) gives the envelope consumer there, or at
    `level` for all."""
    if level is not None:
        check_level(level)
    chosen = []
    for where in (FLIGHT, GROUND):
        scene = scene_for("envelope", where.name, scenes)
        for environment in (where, where.without_retractor()) if where.retractor else (where,):
            chosen.append(StudyScene(environment, level or scene.level, scene.name))
    return chosen


LATCH, STALL, INVALID = "latch", "stall", "invalid"
"""A release's outcome in a draw: it latches, it stalls (jams on its path or never latches), or
its path is invalid under the retractor's pull (no latch time to report)."""


def release_outcomes(module: Module, scheme, scene: StudyScene, properties: PrototypeProperties,
                     jams: list[bool]) -> list[dict]:
    """Each release's outcome in `scene`: {outcome, latch_s (None unless it latches), pull_ratio
    (the pull's worst moment ratio along the release; None without a pull)}. `jams[j]`: whether
    step j's path meets a contact (contact_progress), a stall at every level. An invalid path
    under the pull comes first: its contact, on that path, is no prediction either."""
    rows = []
    for step, jammed in enumerate(jams):
        prediction = predict_step(scene.level, module, scheme, step, properties, scene.environment)
        latch = prediction.time_to_latch_s
        if not prediction.credible:
            outcome = INVALID
        elif jammed or prediction.jammed or not is_finite_number(latch):
            outcome = STALL
        else:
            outcome = LATCH
        rows.append({"outcome": outcome, "latch_s": latch if outcome == LATCH else None,
                     "pull_ratio": None if prediction.pull is None else prediction.pull.worst_ratio})
    return rows


def _jams(module: Module, scheme, clearance: SequenceClearance) -> list[bool]:
    """Per step whether its path jams; a step without a negative margin at the contact search's
    samples cannot."""
    return [clearance.step_least(step) < 0 and contact_progress(module, scheme, step) is not None
            for step in range(len(scheme))]


def evaluate(design: Design, values: Mapping[str, float], scenes: list[StudyScene], planner: bool = True) -> dict:
    """Every figure at one set of inputs: least_clearance_m (None: the structure cannot lie flat),
    interference, the largest batten moment ratio of the squares (placement_checks), with
    `planner` the planner's choice for the drawn structure, and `releases`: per scene label, each
    release's outcome (release_outcomes; None: the structure cannot lie flat, not evaluated)."""
    module = design.as_built(values)
    figures: dict = {"least_clearance_m": None, "interference": True, "batten_moment_ratio": None}
    if planner:
        figures["planner_choice"] = "cannot lie flat"
    if module is None:
        return {**figures, "releases": {scene.label: None for scene in scenes}}
    properties = _properties(values)
    clearance = sequence_clearance(module, design.scheme, CONTACT_SAMPLES)
    jams = _jams(module, design.scheme, clearance)
    figures = {"least_clearance_m": clearance.least, "interference": clearance.least < -ROUNDOFF_M,
               "batten_moment_ratio": float(batten_moment_ratios(module, properties).max())}
    if planner:
        reports = classify_schemes(module, design.limits(values), properties)
        figures["planner_choice"] = next((r.text for r in reports if r.admissible), "none")
    return {**figures, "releases": {scene.label: release_outcomes(module, design.scheme, scene, properties, jams)
                                    for scene in scenes}}


def latch_s(figures: dict, label: str, release: int) -> float | None:
    """Release `release`'s (1-based) latch time in scene `label` of a draw's figures; None: no latch."""
    releases = figures["releases"][label]
    return None if releases is None else releases[release - 1]["latch_s"]


def _draw(rng: np.random.Generator, spec: InputRange) -> float:
    if spec.low == spec.high:
        return spec.low
    if spec.low > 0 and spec.high / spec.low >= LOG_UNIFORM_RATIO:
        return float(math.exp(rng.uniform(math.log(spec.low), math.log(spec.high))))
    return float(rng.uniform(spec.low, spec.high))


def monte_carlo(design: Design, scenes: list[StudyScene], samples: int, seed: int,
                varied: tuple[str, ...] | None = None, planner: bool = True) -> list[dict]:
    """`samples` joint draws of the inputs `varied` (default all; the others nominal), seeded,
    evaluated; each draw keeps the values of the inputs drawn (`values`)."""
    ranges, nominal = design.input_ranges(), design.nominal_values()
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(samples):
        drawn = {name: _draw(rng, ranges[name]) for name in (varied or ranges)}
        draws.append({**evaluate(design, {**nominal, **drawn}, scenes, planner), "values": drawn})
    return draws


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


def release_bands(draws: list[dict], label: str, releases: int) -> list[dict]:
    """Per release in scene `label`: the latch spread (s) over the draws that latch, and among the
    draws that lie flat (`evaluated`) the stalls and the paths invalid under the pull (counts and
    fractions)."""
    bands = []
    for j in range(1, releases + 1):
        outcomes = [d["releases"][label][j - 1] for d in draws if d["releases"][label] is not None]
        latched = [row["latch_s"] for row in outcomes if row["outcome"] == LATCH]
        counts = {kind: sum(row["outcome"] == kind for row in outcomes) for kind in (STALL, INVALID)}
        evaluated = len(outcomes)
        bands.append({"scene": label, "release": j, **_spread(latched), "latched": len(latched),
                      "stalls": counts[STALL], "invalid": counts[INVALID], "evaluated": evaluated,
                      "stall_fraction": counts[STALL] / evaluated if evaluated else None,
                      "invalid_fraction": counts[INVALID] / evaluated if evaluated else None})
    return bands


def run_study(design: Design, scenes: list[StudyScene] | None = None, samples: int = 200, seed: int = 0,
              varied: tuple[str, ...] | None = None) -> dict:
    """The nominal figures, the tornado (each input at its low and high end, the rest nominal)
    and the Monte-Carlo spread of `samples` joint draws in every scene (default study_scenes()),
    as a JSON-ready dict. `varied` names the inputs to vary (default all); the others stay nominal."""
    scenes = study_scenes() if scenes is None else scenes
    every = design.input_ranges()
    unknown = sorted(set(varied or ()) - set(every))
    if unknown:
        raise ValueError(f"unknown inputs {', '.join(unknown)}; choose from {', '.join(every)}")
    if samples < 1:
        raise ValueError(f"samples must be >= 1, got {samples}")
    nominal_values = design.nominal_values()
    ranges = {name: every[name] for name in (varied or every)}
    nominal = evaluate(design, nominal_values, scenes)
    tornado = []
    for name, spec in ranges.items():
        ends = {end: evaluate(design, {**nominal_values, name: value}, scenes)
                for end, value in (("low", spec.low), ("high", spec.high))}
        tornado.append({"input": name, "low": spec.low, "high": spec.high, "nominal": spec.nominal,
                        "source": spec.source, "at_low": ends["low"], "at_high": ends["high"]})
    draws = monte_carlo(design, scenes, samples, seed, tuple(ranges))
    releases = len(design.scheme)
    bands = [{**band, "level": scene.level, "nominal_latch_s": latch_s(nominal, scene.label, band["release"]),
              "nominal_outcome": nominal["releases"][scene.label][band["release"] - 1]["outcome"]}
             for scene in scenes for band in release_bands(draws, scene.label, releases)]
    spread = {key: {"nominal": nominal[key], **_spread([d[key] for d in draws if d[key] is not None])}
              for key in GEOMETRIC_FIGURES}
    choices = [d["planner_choice"] for d in draws]
    return {"samples": samples, "seed": seed, "scheme": _scheme_text(design.scheme), "releases": releases,
            "scenes": [{"label": s.label, "environment": s.environment.name, "retractor": s.environment.retractor,
                        "level": s.level, "scene": s.scene} for s in scenes],
            "allowed_batten_moment_ratio": 1.0 / design.limits(nominal_values).batten_moment_safety_factor,
            "nominal": nominal, "inputs": {k: vars(v) for k, v in ranges.items()}, "tornado": tornado,
            "monte_carlo": spread, "bands": bands, "interference": interference(draws),
            "planner_choice": {c: choices.count(c) / len(choices) for c in sorted(set(choices))}, "draws": draws,
            "envelope_factors": envelope_factors(bands)}


GEOMETRIC_FIGURES = ("least_clearance_m", "batten_moment_ratio")
"""The figures of a draw that do not depend on the scene."""


def _scheme_text(scheme) -> str:
    return "|".join(",".join(str(k) for k in sorted(step.squares)) for step in scheme)


def envelope_factors(bands: list[dict]) -> list[dict]:
    """Per scene and release: the Monte-Carlo's 5th and 95th percentile latch over the nominal
    latch at the scene's level, the factors the monitor's envelope could take instead of x0.5..x2
    if the predictor's envelope takes that level (None where the nominal release does not latch
    or no draw does)."""
    rows = []
    for band in bands:
        latch = band["nominal_latch_s"]
        known = latch is not None and band["p05"] is not None
        rows.append({"scene": band["scene"], "release": band["release"], "predicted_latch_s": latch,
                     "fastest": band["p05"] / latch if known else None,
                     "slowest": band["p95"] / latch if known else None})
    return rows


def envelope_settings(study: dict, scene: str = FLIGHT.label, base: EnvelopeSettings = EnvelopeSettings()
                      ) -> EnvelopeSettings:
    """`base` with each release's latch factors from the study's 5-95 % latch-time spread in
    scene `scene` over its nominal latch: the envelope derived from the inputs' ranges, not declared."""
    rows = [row for row in study["envelope_factors"] if row["scene"] == scene]
    if not rows:
        raise ValueError(f"the study has no scene {scene!r}; it has {', '.join(s['label'] for s in study['scenes'])}")
    missing = [row["release"] for row in rows if row["fastest"] is None]
    if missing:
        raise ValueError(f"release {', '.join(map(str, missing))} in {scene} does not latch at nominal inputs or in "
                         "any draw: no latch factors to derive")
    return replace(base, latch_factors=tuple((row["fastest"], row["slowest"]) for row in rows))


def figure_keys(study: dict) -> list[tuple]:
    """Every figure the study reports a spread of: (name,) for the geometric ones, (scene label,
    release) for the latch times."""
    return [(key,) for key in GEOMETRIC_FIGURES] + [(s["label"], j) for s in study["scenes"]
                                                    for j in range(1, study["releases"] + 1)]


def figure_value(figures: dict, key: tuple) -> float | None:
    """A figure (figure_keys) of one draw's or one tornado end's figures."""
    return figures[key[0]] if len(key) == 1 else latch_s(figures, *key)


def _cells(values) -> str:
    return " ".join("        -" if v is None else f"{v:9.4g}" for v in values)


def _key_text(key: tuple) -> str:
    return key[0] if len(key) == 1 else f"{key[0]}: release {key[1]} latch"


def summary(study: dict) -> str:
    """The study as text: each figure's nominal and spread, stalls, invalid paths and interference,
    the planner's choices, the largest movers, the envelope factors."""
    inter = study["interference"]
    levels = "; ".join(f"{s['label']} at {s['level']}" for s in study["scenes"])
    lines = [f"scheme {study['scheme']}; latch times {levels}; {study['samples']} Monte-Carlo draws "
             f"(seed {study['seed']})",
             f"{'figure':36} {'nominal':>9} {'p05':>9} {'median':>9} {'p95':>9} {'min':>9} {'max':>9}  "
             "latched / stalls / invalid"]
    for key, row in study["monte_carlo"].items():
        lines.append(f"{key:36} " + _cells(row[k] for k in ("nominal", "p05", "median", "p95", "min", "max")))
    for band in study["bands"]:
        name = f"{band['scene']}: release {band['release']} latch"
        lines.append(f"{name:36} " + _cells([band["nominal_latch_s"]] + [band[k] for k in ("p05", "median", "p95",
                                                                                             "min", "max")])
                     + f"  {band['latched']} / {band['stalls']} / {band['invalid']} of {band['evaluated']}"
                     + ("" if band["nominal_outcome"] == LATCH else f" (nominal: {band['nominal_outcome']})"))
    batten = [d["batten_moment_ratio"] for d in study["draws"] if d["batten_moment_ratio"] is not None]
    above = sum(ratio > study["allowed_batten_moment_ratio"] for ratio in batten)
    lines.append(f"batten moment above the allowed {study['allowed_batten_moment_ratio']:.2f} of the peak fold moment "
                 f"in {above} of the {len(batten)} draws that lie flat")
    lines.append(f"interference: {100 * inter['probability']:.0f} % of {inter['draws']} draws"
                 + (f" ({inter['cannot_lie_flat']} cannot lie flat: flanges wider than the gap)"
                    if inter["cannot_lie_flat"] else ""))
    lines.append("planner's choice: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in study["planner_choice"].items()))
    lines.append("largest movers (tornado, |high - low|; a stall, an invalid path or a structure that cannot lie "
                 "flat: -):")
    for key in figure_keys(study):
        top = sorted((r for r in study["tornado"] if tornado_movement(r, key) > UNMOVED),
                     key=lambda r: -tornado_movement(r, key))[:3]
        lines.append(f"  {_key_text(key):36} " + "; ".join(
            f"{r['input']} {_value(figure_value(r['at_low'], key))}..{_value(figure_value(r['at_high'], key))}"
            for r in top))
    for row in study["envelope_factors"]:
        where = f"{row['scene']}, release {row['release']}"
        if row["fastest"] is None:
            lines.append(f"{where}: no envelope factors (no latch at nominal inputs or in any draw)")
        else:
            lines.append(f"{where}: nominal latch {row['predicted_latch_s']:.3f} s; 5-95 % spread "
                         f"x{row['fastest']:.2f}..x{row['slowest']:.2f} of it (declared envelope x0.5..x2)")
    return "\n".join(lines)


def _value(value) -> str:
    return "-" if value is None else f"{value:.4g}"


UNMOVED = 1e-9
"""A tornado movement at or below this (in the figure's SI unit) is roundoff, not an input moving
a figure: the ground test's release 1 moves by 1e-13 s with square 2's hairpin."""


def tornado_movement(row: dict, key: tuple) -> float:
    """How far an input moves a figure between its ends; a figure missing at one end but not both
    (a stall, an invalid path, no flat structure) moves it most."""
    low, high = figure_value(row["at_low"], key), figure_value(row["at_high"], key)
    if low is None or high is None:
        return 0.0 if low is high else math.inf
    return abs(high - low)


PLAN_DRAWS = 48
"""Draws `deploy-ros plan` makes of the inputs: some 90 ms of CPU each on the default structure
(one-DOF latch times in flight), 4.2 s of the 4.8 s a plan takes, and a probability to within
about 7 %."""
PLAN_SEED = 0
PLAN_SCENE = StudyScene(FLIGHT, ONE_DOF, None)
"""The plan's latch bands: in flight at the cheapest level with dynamics, for the plan's time;
`deploy-ros sensitivity` gives them at the scene table's levels (the reference, whose release 2
latches later)."""


def plan_uncertainty(design: Design, draws: int = PLAN_DRAWS, seed: int = PLAN_SEED) -> dict:
    """What the planner reports beside its verdict on the judged scheme at the configured placement:
    the probability of interference over the input ranges with its draw count and seed, how many of
    the draws cannot lie flat, and per release the latch band (one-DOF, flight) and the stalls."""
    runs = monte_carlo(design, [PLAN_SCENE], draws, seed, planner=False)
    share = interference(runs)
    return {"interference_probability": share["probability"], "interference_draws": share["draws"],
            "interference_seed": seed, "cannot_lie_flat_draws": share["cannot_lie_flat"],
            "latch_level": PLAN_SCENE.level, "latch_bands": release_bands(runs, PLAN_SCENE.label, len(design.scheme))}
