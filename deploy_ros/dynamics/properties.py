"""Material and fold properties of the prototype that drive the reduced-order dynamics.

Every field carries its unit and source: "paper" (Pedivellano, Gdoutos and Pellegrino, the seed
paper), "ref. N" (that paper's reference N), or "nominal" (an engineering estimate where no
published figure was at hand: replace it with the hardware's measured value). The fold law is
Seffen and Pellegrino's (ref. 4): a localized fold in a tape spring needs a high peak moment to
form and a lower, constant moment to propagate; M* = (1 +/- nu) D alpha for opposite/equal-sense
bending of a tape of bending stiffness D = E t^3 / (12 (1 - nu^2)) subtending alpha.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Mapping

import numpy as np

from ..kinematics.section import LongeronSection
from deploy_ros.model.validation import is_finite_number


def _spec(unit: str, source: str, note: str) -> dict:
    return {"unit": unit, "source": source, "note": note}


CAN_BE_ZERO = ("hinge_damping_nms_per_rad", "retractor_tension_star_n", "retractor_tension_flat_n", "offload_fraction")
"""Fields that may be 0: no damping, a slack retractor, no offload."""
FRACTIONS = ("offload_fraction",)
"""Fields that are fractions (at most 1)."""


@dataclass(frozen=True)
class PrototypeProperties:
    """Properties of one strip's longerons, battens, connectors and folds (SI units)."""

    laminate_thickness_m: float = field(default=70e-6, metadata=_spec(
        "m", "nominal", "TRAC flange laminate [+-45GF/0CF/+-45GF] (paper Sec. IV, ref. 15): three thin plies"))
    laminate_density_kg_m3: float = field(default=1800.0, metadata=_spec(
        "kg/m^3", "nominal", "glass-dominated GFRP/CFRP laminate"))
    laminate_bending_modulus_pa: float = field(default=20e9, metadata=_spec(
        "Pa", "nominal", "bending modulus, +-45 glass outer plies dominate"))
    laminate_poisson_ratio: float = field(default=0.35, metadata=_spec("-", "nominal", "nu of the laminate"))
    batten_thickness_m: float = field(default=600e-6, metadata=_spec(
        "m", "paper", "Sec. V: the 600 um-thick battens"))
    batten_width_m: float = field(default=6e-3, metadata=_spec("m", "nominal", "rectangular batten section"))
    batten_bending_modulus_pa: float = field(default=70e9, metadata=_spec(
        "Pa", "nominal", "CFRP strip in bending: woven or quasi-isotropic carbon"))
    batten_shear_modulus_pa: float = field(default=4.5e9, metadata=_spec(
        "Pa", "nominal", "in-plane shear modulus of the CFRP strip (its torsion)"))
    batten_density_kg_m3: float = field(default=1550.0, metadata=_spec("kg/m^3", "nominal", "CFRP"))
    connector_mass_kg: float = field(default=2e-3, metadata=_spec(
        "kg", "nominal", "each strip-cord connector, two per diagonal batten (paper Sec. II)"))
    peak_to_propagation_moment: float = field(default=4.0, metadata=_spec(
        "-", "nominal", "M_peak / M*: 'a high peak moment and a lower propagation moment' (ref. 4)"))
    snap_rotation_rad: float = field(default=0.05, metadata=_spec(
        "rad", "nominal", "fold rotation where the straight-tape branch reaches M_peak"))
    hinge_damping_nms_per_rad: float = field(default=2e-5, metadata=_spec(
        "N m s/rad", "nominal", "viscous damping of each longeron fold"))
    sheet_areal_density_kg_m2: float = field(default=0.030, metadata=_spec(
        "kg/m^2", "nominal", "the flexible sheet over each strip's panels with its adhesive and its share of the "
                             "functional-element dummies (25 um polyimide alone is 35 g/m^2)"))
    cord_axial_stiffness_n: float = field(default=1e4, metadata=_spec(
        "N", "nominal", "EA of a diagonal cord with its connectors' compliance: stiffness EA/L once taut"))
    retractor_tension_star_n: float = field(default=3.0, metadata=_spec(
        "N", "paper", "ground test: cord retractor tension with the structure folded, 'less than 4 N' (Sec. V)"))
    retractor_tension_flat_n: float = field(default=1.0, metadata=_spec(
        "N", "nominal", "ground test: retractor tension at flat: a spring retractor relaxes as it reels the cord in"))
    offload_fraction: float = field(default=0.9, metadata=_spec(
        "-", "nominal", "ground test: share of every element's weight a constant-force offload carries (soft "
                        "suspension lines of negligible mass, or helium: no added inertia or stiffness)"))
    drag_coefficient: float = field(default=1.2, metadata=_spec(
        "-", "nominal", "ground test: C_d of a panel moving normal to itself (a flat plate, Hoerner)"))

    def __post_init__(self):
        for spec in fields(self):
            value = getattr(self, spec.name)
            if not is_finite_number(value):
                raise ValueError(f"{spec.name} must be a finite number, got {value!r}")
            if value < 0 or (value == 0 and spec.name not in CAN_BE_ZERO):
                raise ValueError(f"{spec.name} must be > 0, got {value!r}")
        for name in FRACTIONS:
            if getattr(self, name) > 1:
                raise ValueError(f"{name} must be <= 1, got {getattr(self, name)!r}")
        if not self.laminate_poisson_ratio < 1:
            raise ValueError(f"laminate_poisson_ratio must be < 1, got {self.laminate_poisson_ratio}")
        if self.peak_to_propagation_moment < 1:
            raise ValueError("peak_to_propagation_moment must be >= 1: the peak is never below the propagation moment")

    def longeron_mass_per_length(self, section: LongeronSection) -> float:
        """kg/m of one TRAC longeron of `section`: two flanges of laminate."""
        return 2 * section.flange_arc_length_m * self.laminate_thickness_m * self.laminate_density_kg_m3

    @property
    def batten_mass_per_length(self) -> float:
        """kg/m of a batten."""
        return self.batten_thickness_m * self.batten_width_m * self.batten_density_kg_m3

    def fold_law(self, section: LongeronSection) -> "FoldMomentLaw":
        """The moment-rotation law of one fold of a longeron of `section`."""
        nu = self.laminate_poisson_ratio
        stiffness = self.laminate_bending_modulus_pa * self.laminate_thickness_m ** 3 / (12 * (1 - nu ** 2))
        # One flange bends in opposite sense, the other in equal sense: (1 + nu) + (1 - nu) = 2.
        propagation = 2 * stiffness * section.flange_subtended_angle_rad
        return FoldMomentLaw(propagation, self.peak_to_propagation_moment * propagation, self.snap_rotation_rad)


@dataclass(frozen=True)
class FoldMomentLaw:
    """Opening moment of a localized fold against its rotation beta from straight (rad).

    Forming needs the peak moment (the straight-tape branch rises to peak_nm at snap_rotation_rad,
    then the fold snaps to the propagation plateau). Opening follows the plateau down to where it
    meets the straight branch at kink_rotation, then that branch to zero: min(M*, K beta).
    """

    propagation_nm: float
    peak_nm: float
    snap_rotation_rad: float

    @property
    def stiffness(self) -> float:
        """K, N m/rad of the straight-tape branch."""
        return self.peak_nm / self.snap_rotation_rad

    @property
    def kink_rotation(self) -> float:
        """beta where the opening path leaves the plateau for the straight branch."""
        return self.propagation_nm / self.stiffness

    def moment(self, beta: float) -> float:
        """Moment (N m) opening the fold at rotation beta; negative past straight (it restores)."""
        return min(self.propagation_nm, self.stiffness * beta)

    def released_energy(self, beta: float) -> float:
        """Work (J) the fold does opening from beta to straight."""
        kink = self.kink_rotation
        if beta <= kink:
            return 0.5 * self.stiffness * beta ** 2
        return self.propagation_nm * (beta - kink) + 0.5 * self.stiffness * kink ** 2


PROTOTYPE = PrototypeProperties()
"""The 1.7 m prototype's properties as assumed here (see each field's source)."""


def property_table(section: LongeronSection, properties: PrototypeProperties = PROTOTYPE) -> list[dict]:
    """Every assumed property and the derived ones for longerons of `section`, as rows
    {name, value, unit, source, note}."""
    rows = [{"name": spec.name, "value": getattr(properties, spec.name), **spec.metadata} for spec in fields(properties)]
    law = properties.fold_law(section)
    derived = (
        ("longeron_mass_per_length", properties.longeron_mass_per_length(section), "kg/m", "2 flanges x arc x t x rho"),
        ("batten_mass_per_length", properties.batten_mass_per_length, "kg/m", "t x w x rho"),
        ("fold_propagation_moment", law.propagation_nm, "N m", "ref. 4: (1+nu) D alpha + (1-nu) D alpha"),
        ("fold_peak_moment", law.peak_nm, "N m", "ratio x M*"),
        ("fold_stiffness", law.stiffness, "N m/rad", "M_peak / snap rotation"),
    )
    rows += [{"name": name, "value": value, "unit": unit, "source": "derived", "note": note}
             for name, value, unit, note in derived]
    return rows


PROPERTY_GUESSES: Mapping[str, tuple[float, float, str]] = {
    "laminate_thickness_m": (50e-6, 100e-6, "TRAC flange laminates of two to four thin plies, 17-30 um each (ref. 15)"),
    "laminate_density_kg_m3": (1500.0, 2000.0, "glass/carbon fibre laminates, resin-rich to fibre-rich"),
    "laminate_bending_modulus_pa": (12e9, 30e9, "+-45 glass outside (~12 GPa) up to a stiffer carbon share "
                                                "(~30 GPa); no measured figure for this laminate"),
    "laminate_poisson_ratio": (0.25, 0.45, "a +-45-dominated laminate: 0.3-0.5 in-plane, lower in bending"),
    "batten_thickness_m": (570e-6, 630e-6, "the paper's 600 um, +-5% laminate tolerance"),
    "batten_width_m": (4e-3, 8e-3, "rectangular batten section: nominal, no figure in the paper"),
    "batten_bending_modulus_pa": (40e9, 130e9, "a woven or glass-rich strip (~40 GPa) up to unidirectional "
                                               "carbon (~130 GPa); the paper gives only the thickness"),
    "batten_shear_modulus_pa": (3e9, 6e9, "in-plane shear modulus of CFRP laminates"),
    "batten_density_kg_m3": (1450.0, 1650.0, "CFRP"),
    "connector_mass_kg": (1e-3, 4e-3, "a printed or machined strip-cord clip with its share of cord, half to twice 2 g"),
    "peak_to_propagation_moment": (2.0, 8.0, "ref. 4: the peak moment of a tape-spring fold is several times its "
                                             "propagation moment"),
    "snap_rotation_rad": (0.02, 0.1, "where the straight branch reaches the peak: a few degrees"),
    "hinge_damping_nms_per_rad": (5e-6, 5e-5, "viscous fold damping: no measured figure, a decade around 2e-5"),
    "cord_axial_stiffness_n": (2e3, 5e4, "EA of a 0.5-1 mm aramid or UHMWPE cord, softened by its connectors"),
    "sheet_areal_density_kg_m2": (0.010, 0.060, "a bare 7.5 um film up to 25 um polyimide with adhesive and "
                                                "dense functional-element dummies"),
    "retractor_tension_star_n": (0.0, 4.0, "'less than 4 N' during unfolding (paper Sec. V): slack included"),
    "retractor_tension_flat_n": (0.0, 4.0, "the retractor's tension once reeled in: 'less than 4 N', no other figure"),
    "offload_fraction": (0.7, 1.0, "a gravity offload of a ground test carries most of the weight; its share is "
                                   "not in the paper"),
    "drag_coefficient": (1.0, 2.0, "flat plate normal to the flow: ~1.2 for a square plate, ~2 for a long strip"),
}
"""Plausible range (low, high) of every property and where the range comes from."""

PROPERTY_RANGES: Mapping[str, tuple[float, float]] = {name: PROPERTY_GUESSES[name][:2] for name in (
    "laminate_thickness_m", "laminate_bending_modulus_pa", "connector_mass_kg", "peak_to_propagation_moment",
    "snap_rotation_rad", "hinge_damping_nms_per_rad")}
"""The properties a simulated structure draws its own values of (draw_properties), each within
its PROPERTY_GUESSES range; every other field keeps its PROTOTYPE value."""

LOG_UNIFORM_RATIO = 3.0
"""A range whose high/low is at least this is drawn log-uniform (every decade alike)."""


def draw_properties(rng: np.random.Generator, ranges: Mapping[str, tuple[float, float]] = PROPERTY_RANGES,
                    base: PrototypeProperties = PROTOTYPE) -> PrototypeProperties:
    """`base` with every field of `ranges` drawn within its range: uniform, or log-uniform for a
    wide one not reaching 0 (LOG_UNIFORM_RATIO)."""
    drawn = {}
    for name, (low, high) in ranges.items():
        if not 0 <= low <= high:
            raise ValueError(f"range of {name} = {(low, high)} must have 0 <= low <= high")
        if low > 0 and high / low >= LOG_UNIFORM_RATIO:
            drawn[name] = float(math.exp(rng.uniform(math.log(low), math.log(high))))
        else:
            drawn[name] = float(rng.uniform(low, high))
    return replace(base, **drawn)
