"""The energy balance of a release: the work of every drive and resistance against the kinetic
energy the release ends with and the energy its events took.

Per half-strip, from the release (at rest) to the end of its history: the conservative terms'
work is minus the change of their stored energy (folds opening and formed, folds forming,
battens, gravity, offload, retractor, cords); the dissipative terms' is minus the work their
power took, integrated along the history with it (hinge damping, drag). The events take the
rest: a latch, a contact or a return to the star takes the kinetic energy of the coordinate it
stops (an inelastic impulse), a snap the energy a forming fold drops from its peak. So

    sum(work) = sum(absorbed) + kinetic energy left at the end

within the integrator's tolerance; `residual` is what is left over.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .coupled import CoupledHistory, CoupledStepModel
from .integrate import ReleaseHistory
from .model import ReleaseStepModel
from deploy_ros.model.validation import is_finite_number

DISSIPATIVE = ("damping", "drag")


@dataclass(frozen=True)
class EnergyBalance:
    """Work (J, > 0 into motion) of every term, the energy each kind of event took (J) and the
    kinetic energy left moving at the end (J)."""

    work_j: dict[str, float]
    absorbed_j: dict[str, float]
    kinetic_end_j: float

    @property
    def residual_j(self) -> float:
        return sum(self.work_j.values()) - sum(self.absorbed_j.values()) - self.kinetic_end_j

    @property
    def scale_j(self) -> float:
        """The largest flow of energy in the balance: what the residual is relative to."""
        return max(max(map(abs, self.work_j.values()), default=0.0), sum(self.absorbed_j.values()), 1e-300)

    @property
    def relative_residual(self) -> float:
        return abs(self.residual_j) / self.scale_j

    def as_dict(self) -> dict:
        return {"work_j": dict(self.work_j), "absorbed_j": dict(self.absorbed_j), "kinetic_end_j": self.kinetic_end_j,
                "residual_j": self.residual_j, "relative_residual": self.relative_residual}


def _conservative_work(start: dict[str, float], end: dict[str, float]) -> dict[str, float]:
    return {name: start.get(name, 0.0) - end.get(name, 0.0) for name in sorted(set(start) | set(end))}


def one_dof_balance(model: ReleaseStepModel, history: ReleaseHistory) -> EnergyBalance:
    """The balance of a one-DOF release: its end (latch, contact, star) takes the kinetic energy it arrives with."""
    formed = is_finite_number(history.snapped_s)
    start = model.potentials(0.0)
    end_model = model.snapped() if formed else model
    p_end = float(history.p[-1])
    work = _conservative_work(start, end_model.potentials(p_end)) | {
        name: -value for name, value in zip(DISSIPATIVE, history.dissipated_j)}
    arriving = end_model.kinetic(p_end, history.end_rate)
    absorbed = {"snap": model.drive.snap_loss_j} if formed else {}
    if history.latched:
        absorbed["latch"] = arriving
    elif history.jammed:
        absorbed["contact"] = arriving
    elif p_end <= 0.0:
        absorbed["star"] = arriving
    else:  # still moving at the horizon
        return EnergyBalance(work, absorbed, arriving)
    return EnergyBalance(work, absorbed, 0.0)


def coupled_balance(model: CoupledStepModel, history: CoupledHistory) -> EnergyBalance:
    """The balance of a per-square release from its recorded events."""
    formed = np.zeros(model.dof, dtype=bool)
    absorbed: dict[str, float] = {}
    for _, what, coordinate, energy in history.absorbed:
        absorbed[what] = absorbed.get(what, 0.0) + energy
        if what == "snap":
            formed[coordinate] = True
    p_end, rate_end = history.p[-1], history.p_dot[-1]
    work = _conservative_work(model.potentials(np.zeros(model.dof), np.zeros(model.dof, dtype=bool)),
                              model.potentials(p_end, formed))
    work |= {name: -value for name, value in zip(DISSIPATIVE, history.dissipated_j)}
    return EnergyBalance(work, absorbed, model.kinetic(p_end, rate_end))


def release_balance(prediction) -> EnergyBalance | None:
    """The balance of a dynamics.levels.StepPrediction (None for a level without dynamics)."""
    if prediction.history is None:
        return None
    if isinstance(prediction.model, ReleaseStepModel):
        return one_dof_balance(prediction.model, prediction.history)
    return coupled_balance(prediction.model, prediction.history)
