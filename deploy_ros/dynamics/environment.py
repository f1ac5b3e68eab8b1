"""Where a release happens: in orbit (flight) or in a ground test, and the loads that come with it.

A ground test (the paper's Sec. V prototype, central axis vertical) has gravity along -z, a
gravity offload carrying a share of every element's weight (properties.offload_fraction: a
constant-force offload of negligible mass, such as soft suspension lines or helium, which adds
neither inertia nor stiffness), still air at sea level resisting every panel's motion normal to
itself (quadratic drag, properties.drag_coefficient) and the spring retractor on the diagonal
cords (properties.retractor_tension_*). Flight has none of these: in orbit the cords are
tensioned by the sequence's tension step at the end, not during the releases.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

STANDARD_GRAVITY_M_S2 = 9.80665
SEA_LEVEL_AIR_DENSITY_KG_M3 = 1.225
"""ISA sea level, 15 deg C: the lab's air (a lab at altitude has less: 1.0 at 2 km)."""


@dataclass(frozen=True)
class Environment:
    """The conditions of a release: gravity (m/s^2 along -z), air density (kg/m^3), whether a
    gravity offload carries part of the weight and whether the cord retractor pulls."""

    name: str
    description: str
    gravity_m_s2: float
    air_density_kg_m3: float
    offload: bool
    retractor: bool

    @property
    def label(self) -> str:
        """The name with the retractor's state where the environment could have one."""
        return self.name if self.retractor or self.name == FLIGHT.name else f"{self.name}, retractor off"

    def without_retractor(self) -> "Environment":
        """The same conditions with the retractor slack."""
        return replace(self, retractor=False)


FLIGHT = Environment("flight", "in orbit: no gravity, no air, no retractor during the releases", 0.0, 0.0, False, False)
GROUND = Environment("ground", "ground test: 1 g along -z with a gravity offload, still sea-level air, the cord "
                               "retractor", STANDARD_GRAVITY_M_S2, SEA_LEVEL_AIR_DENSITY_KG_M3, True, True)
ENVIRONMENTS = {env.name: env for env in (FLIGHT, GROUND)}


def environment(name: str) -> Environment:
    """An environment by name, or ValueError listing the valid names."""
    if name not in ENVIRONMENTS:
        raise ValueError(f"unknown environment {name!r}; choose one of {', '.join(ENVIRONMENTS)}")
    return ENVIRONMENTS[name]
