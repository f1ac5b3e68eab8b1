"""The diagonal batten where a fold reaches it: the share of the fold's rotation it takes, its
bending and torsion, the energy it stores and the moment it puts on the longerons.

Where the outer fold lies well inside L2's tip, the fold turns the end panel about the fold line
and the diagonal batten rides on that panel, straight. A localized fold occupies an arc of the
longeron (R times its rotation, deploy_ros.kinematics.section); once the L2 half of that arc
reaches the tip, the rotation it cannot take there goes into the batten, and with the fold beyond
the tip (the paper's relocation of hairpin set 2, Sec. V) all of it does. The share taken by the
batten is q = clip(1/2 - le / arc, 0, 1), le = L2/2 - d the fold's distance inside the tip: 0 with
the whole arc on L2, 1/2 with the fold at the tip, 1 from half an arc beyond it.

The batten (length l = sqrt(2) b) is joined rigidly to both longerons (the FE model's kinematic
couplings, paper Sec. IV): its ends keep the directions of L2 at D and of L1's end segment at C.
The panels turn relative to each other by psi about the fold line, which crosses the batten at
45 deg, so the batten takes q psi sin 45 of bending and q psi cos 45 of twist, the bending at the
crossing, a = sqrt(2) max(-le, 0) from D. As a clamped-clamped beam with that kink between its
ends (small deflections: the end slopes to the chord are q psi sin 45 (l - a)/l and
q psi sin 45 a/l), it stores

    U_bend = (2 EI / l^3) (q psi sin 45)^2 (a^2 - a c + c^2),   c = l - a,

with end moments M_D = (2 EI / l^2) q psi sin 45 |2c - a| and M_C = (2 EI / l^2) q psi sin 45 |2a - c|;
the twist is uniform, U_twist = (GJ / 2l) (q psi cos 45)^2, torque T = GJ q psi cos 45 / l. About
the longeron's own folding axis (the fold line's direction) a joint's moment is (M + T) / sqrt 2,
to be kept below the longeron's peak fold moment (the moment that buckles it into a fold) by a
safety factor. EI = E w t^3 / 12 and GJ = G w t^3 / 3 of the thin rectangular batten.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..kinematics.section import LongeronSection
from ..kinematics.strip import SQRT2, StripGeometry
from .properties import PrototypeProperties

HALF_SQRT2 = SQRT2 / 2
"""sin 45 = cos 45: the fold line crosses the diagonal batten at 45 deg."""


@dataclass(frozen=True)
class BattenBending:
    """How one half-strip's diagonal batten answers a rotation of its outer fold.

    share: q, the part of the fold's rotation the batten takes (0 when it rides straight);
    crossing_m: a, where along the batten (from D) the rotation enters it;
    stiffness_nm_per_rad: K, U = K (psi)^2 / 2 for a fold rotation psi;
    joint_moment_per_rad: the larger joint's moment about the longeron's folding axis per unit psi;
    peak_moment_nm: the longerons' peak fold moment it is compared with.
    """

    share: float
    crossing_m: float
    length_m: float
    stiffness_nm_per_rad: float
    joint_moment_per_rad: float
    peak_moment_nm: float
    strain_per_rad: float

    def energy(self, psi: float) -> float:
        """Stored energy (J) at fold rotation psi (0 when the fold is flat)."""
        return 0.5 * self.stiffness_nm_per_rad * psi * psi

    def moment(self, psi: float) -> float:
        """Generalized moment (N m) the batten exerts opening the fold at rotation psi."""
        return self.stiffness_nm_per_rad * psi

    def joint_moment(self, psi: float) -> float:
        """Largest moment (N m) on a longeron, about its folding axis, at fold rotation psi."""
        return self.joint_moment_per_rad * psi

    def moment_ratio(self, psi: float) -> float:
        """joint_moment over the longerons' peak fold moment: >= 1 buckles a longeron."""
        return self.joint_moment(psi) / self.peak_moment_nm

    def surface_strain(self, psi: float) -> float:
        """Largest bending strain at the batten's surface (its own strength) at fold rotation psi."""
        return self.strain_per_rad * psi


def batten_share(geometry: StripGeometry, section: LongeronSection) -> float:
    """q: the part of the outer fold's rotation the diagonal batten takes, what L2 does not."""
    return 1.0 - section.fold_share(geometry.le)


def batten_bending(geometry: StripGeometry, section: LongeronSection,
                   properties: PrototypeProperties) -> BattenBending:
    """The batten of one half-strip of `geometry` (see the module's derivation)."""
    q = batten_share(geometry, section)
    length = SQRT2 * geometry.b
    a = geometry.batten_crossing
    c = length - a
    t, w = properties.batten_thickness_m, properties.batten_width_m
    ei = properties.batten_bending_modulus_pa * w * t ** 3 / 12
    gj = properties.batten_shear_modulus_pa * w * t ** 3 / 3
    bend, twist = q * HALF_SQRT2, q * HALF_SQRT2  # per unit fold rotation
    stiffness = 4 * ei / length ** 3 * bend ** 2 * (a * a - a * c + c * c) + gj / length * twist ** 2
    end_moment = 2 * ei / length ** 2 * bend * max(abs(2 * c - a), abs(2 * a - c))
    torque = gj * twist / length
    peak = properties.fold_law(section).peak_nm
    strain = end_moment / ei * t / 2 if ei > 0 else 0.0
    return BattenBending(q, a, length, stiffness, (end_moment + torque) * HALF_SQRT2, peak, strain)
