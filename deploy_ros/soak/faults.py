"""The random faults of one soak run, drawn from a seeded generator (pure): process kills with a
restart, hairpin faults, a sensor dropout, and when the catalogue of bad inputs is published."""
from __future__ import annotations

import random
from dataclasses import dataclass, field

KILLABLE = ("sequencer", "hairpin_set1", "hairpin_set2", "coil_mechanism", "predictor", "monitor",
            "structure_simulator")
"""Node processes the soak kills (SIGKILL) and restarts."""

BAD_INPUTS_AT_S = 1.0
"""After the goal, the catalogue of bad inputs is published over about a second while every
process is still up, so that each refusal can be asked for."""
FIRST_KILL_AT_S = BAD_INPUTS_AT_S + 3.0


@dataclass(frozen=True)
class Kill:
    at_s: float  # after the first goal
    process: str
    restart_after_s: float


@dataclass(frozen=True)
class FaultScenario:
    kills: tuple[Kill, ...] = ()
    parameters: dict = field(default_factory=dict)  # node -> {parameter: value}, set at start
    dropout: tuple[float, float] | None = None  # (at_s, duration_s) of no measurements

    def describe(self) -> str:
        parts = [f"kill {k.process} at {k.at_s:.1f} s, restart {k.restart_after_s:.1f} s later" for k in self.kills]
        parts += [f"{node}: {values}" for node, values in self.parameters.items()]
        if self.dropout:
            parts.append(f"sensor dropout at {self.dropout[0]:.1f} s for {self.dropout[1]:.1f} s")
        return "; ".join(parts) or "no fault"


def draw_scenario(rng: random.Random, span_s: float = 14.0) -> FaultScenario:
    """Random faults within `span_s` s of the first goal (a nominal fast run takes about 10 s)."""
    kills = []
    for probability in (0.7, 0.3):
        if rng.random() < probability:
            process = rng.choice(("sequencer",) * 2 + KILLABLE)
            kills.append(Kill(round(rng.uniform(FIRST_KILL_AT_S, span_s), 2), process,
                              round(rng.uniform(0.3, 3.0), 2)))
    parameters = {}
    if rng.random() < 0.3:
        node = rng.choice(("hairpin_set1", "hairpin_set2"))
        actuator = f"set{node[-1]}_arm{rng.randrange(4)}"
        fault = rng.choice(("fault_late", "fault_lose_ack", "fault_stuck"))
        parameters[node] = {fault: actuator, **({"fault_late_s": 1.5} if fault == "fault_late" else {})}
    dropout = None
    if rng.random() < 0.2:
        dropout = (round(rng.uniform(FIRST_KILL_AT_S, span_s), 2), round(rng.uniform(0.5, 3.0), 2))
    return FaultScenario(tuple(sorted(kills, key=lambda k: k.at_s)), parameters, dropout)
