"""Time histories of release steps: explicit and implicit integrators with event-located latching,
and a fixed-step integrator that only notices the latch at the end of a step.

Latching: when the released folds reach straight (p = 1) they lock; the step ends there and the
configuration stays flat. The folded star (p = 0) is a hard stop, the strips in contact: a step
whose net force at the star does not open it, or that falls back to it, stalls there. Where the
step's path jams (the model's contact_progress: two squares' longerons meet), the moving strips
stop against the others and stay (an inelastic contact): the step stalls there, never latches. The kink
of the fold law (plateau to straight branch) and the snap of folds a partial phase forms (the
model changes branch there) are located as events too, so the adaptive integrators restart on a
smooth right-hand side.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from .model import ReleaseStepModel
from deploy_ros.model.validation import is_finite_number

HORIZON_S = 10.0
"""A step that has not latched after this long is reported as stalled (the default sequence
gives a release 10 s to settle)."""
LATCH_TIME_TOLERANCE_S = 1e-3
"""A dynamics result whose latch time is off by more than this fails: a fifth of a 200 Hz period."""
DENSE_SAMPLE_S = 1e-3
"""Adaptive solutions are resampled from their dense output at this spacing for the timing profile."""


@dataclass(frozen=True)
class ReleaseHistory:
    """p(t), pdot(t) of one release step from release (t = 0); after a latch p stays 1."""

    method: str
    t: np.ndarray
    p: np.ndarray
    p_dot: np.ndarray
    latched: bool
    rhs_evaluations: int
    peak_fold_rate_rad_s: float
    jammed: bool = False  # stopped by contact short of the latch
    end_rate: float = 0.0  # dp/dt arriving at the latch or the stop, before it is held
    snapped_s: float = math.inf  # when folds the step forms snapped (inf: they did not)
    dissipated_j: tuple[float, float] = (0.0, 0.0)  # work the hinge damping and the drag took, J

    def __post_init__(self):
        object.__setattr__(self, "_curve", CubicHermiteSpline(self.t, self.p, self.p_dot))

    @property
    def time_to_latch_s(self) -> float:
        """Time from release to latch; inf if the step stalled."""
        return float(self.t[-1]) if self.latched else math.inf

    @property
    def peak_progress_rate(self) -> float:
        """max |dp/dt| (1/s); the strip rotation rate of a full-phase square is pi/2 times it."""
        return float(np.max(abs(self.p_dot)))

    def progress(self, elapsed_s) -> np.ndarray:
        """Fold progress at times since release (clipped to the history; 1 after a latch)."""
        elapsed = np.clip(np.asarray(elapsed_s, dtype=float), 0.0, self.t[-1])
        return np.where(elapsed >= self.t[-1], self.p[-1], np.clip(self._curve(elapsed), 0.0, 1.0))

    def rate(self, elapsed_s) -> np.ndarray:
        """dp/dt at times since release (the history's own, unclipped)."""
        return self._curve(np.clip(np.asarray(elapsed_s, dtype=float), 0.0, self.t[-1]), 1)


class SquareLatches:
    """What `latch_s` (per released square, when it latched; inf where it did not) says of a release."""

    latch_s: tuple[float, ...]

    @property
    def latched(self) -> bool:
        return all(is_finite_number(t) for t in self.latch_s)

    @property
    def time_to_latch_s(self) -> float:
        """When the last released square latched; inf if one did not."""
        return max(self.latch_s)


def latch_time_error(latch_s: float, reference_latch_s: float) -> float:
    """|latch time - reference latch time| (s), inf standing for a stalled step: 0 if both
    stalled, inf if only one did."""
    if math.isinf(latch_s) or math.isinf(reference_latch_s):
        return 0.0 if latch_s == reference_latch_s else math.inf
    return abs(latch_s - reference_latch_s)


STATE = 4
"""The integrated state: p, dp/dt and the work the hinge damping and the drag have taken (their
power integrated along the history, for the energy balance)."""


def _right_hand_side(model: ReleaseStepModel, counter: list[int]) -> Callable:
    def rhs(_t, y):
        counter[0] += 1
        return np.array([y[1], *model.derivatives(y[0], y[1])])
    return rhs


def _peak_fold_rate(model: ReleaseStepModel, p: np.ndarray, p_dot: np.ndarray) -> float:
    return max((model.fold_rate(min(q, 1.0), rate) for q, rate in zip(p, p_dot)), default=0.0)


def _history(model, method, t, y, latched, evaluations, horizon_s, jammed=False,
             snapped_s=math.inf) -> ReleaseHistory:
    """The history of states y (STATE, samples), its end on the latch (p = 1) or, stopped on
    the star or against the contact (`jammed`), at rest there until the horizon."""
    t, (p, p_dot) = np.asarray(t, dtype=float), np.array(y[:2], dtype=float)
    end_rate = float(p_dot[-1])
    if latched:
        p[-1] = 1.0
    elif p[-1] <= 0.0 or jammed:
        p[-1], p_dot[-1] = (model.contact_progress if jammed else 0.0), 0.0
        if t[-1] < horizon_s:
            t, p, p_dot = np.append(t, horizon_s), np.append(p, p[-1]), np.append(p_dot, 0.0)
    return ReleaseHistory(method, t, p, p_dot, latched, evaluations, _peak_fold_rate(model, p, p_dot), jammed,
                          end_rate, snapped_s, (float(y[2][-1]), float(y[3][-1])))


def _stalled_at_star(model: ReleaseStepModel, method: str, horizon_s: float) -> ReleaseHistory | None:
    """The history of a release whose net force at the star does not open it, or that jams at
    once; None if it opens."""
    if model.acceleration(0.0, 0.0) > 0.0 and model.contact_progress != 0.0:
        return None
    return _history(model, method, [0.0], np.zeros((STATE, 1)), False, 1, horizon_s,
                    jammed=model.contact_progress == 0.0)


def integrate_with_events(model: ReleaseStepModel, solver: str = "RK45", rtol: float = 1e-8,
                          atol: float = 1e-10, horizon_s: float = HORIZON_S) -> ReleaseHistory:
    """Adaptive scipy integration (solver "RK45", "DOP853" explicit; "Radau", "BDF" implicit) with
    the latch, the fold-law kinks and the forming folds' snap located as events; restarts at each
    kink and continues on the snapped model after a snap."""
    name = f"{solver} events"
    stalled = _stalled_at_star(model, name, horizon_s)
    if stalled is not None:
        return stalled
    counter = [0]
    rhs = _right_hand_side(model, counter)

    def latch(_t, y):
        return y[0] - 1.0
    latch.terminal, latch.direction = True, 1.0

    def back_at_star(_t, y):
        return y[0]
    back_at_star.terminal, back_at_star.direction = True, -1.0

    def contact(_t, y):
        return y[0] - model.contact_progress
    contact.terminal, contact.direction = True, 1.0
    stops = [latch, back_at_star] + ([contact] if model.contact_progress is not None else [])
    pending = [k for k in model.kink_progress if model.contact_progress is None or k < model.contact_progress]
    if model.snap_progress is not None:
        pending.append(model.snap_progress)
    t0, y0 = 0.0, np.zeros(STATE)
    samples_t, samples_y = [], []
    snapped_s = math.inf
    while True:
        kinks = []
        for level in pending:
            def kink(_t, y, level=level):
                return y[0] - level
            kink.terminal, kink.direction = True, 1.0
            kinks.append(kink)
        sol = solve_ivp(rhs, (t0, horizon_s), y0, method=solver, rtol=rtol, atol=atol,
                        events=[*stops, *kinks], dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"{solver} failed: {sol.message}")
        t_end = sol.t[-1]
        grid = np.arange(t0, t_end, DENSE_SAMPLE_S)
        grid = np.append(grid[grid < t_end], t_end)
        samples_t.append(grid)
        samples_y.append(sol.sol(grid))
        hit = [k for k, times in enumerate(sol.t_events) if times.size]
        if not hit or hit[0] < len(stops):
            latched, jammed = hit[:1] == [0], hit[:1] == [2]
            break
        level = pending.pop(hit[0] - len(stops))
        if level == model.snap_progress:
            model, snapped_s = model.snapped(), t_end
            rhs = _right_hand_side(model, counter)
        t0, y0 = t_end, sol.y[:, -1]
        samples_t[-1], samples_y[-1] = samples_t[-1][:-1], samples_y[-1][:, :-1]  # the restart repeats it
    t = np.concatenate(samples_t)
    y = np.concatenate(samples_y, axis=1)
    return _history(model, name, t, y, latched, counter[0], horizon_s, jammed, snapped_s)


def integrate_fixed_step(model: ReleaseStepModel, dt: float, horizon_s: float = HORIZON_S) -> ReleaseHistory:
    """Classical 4th-order Runge-Kutta at a fixed step; the latch is the first step ending at
    p >= 1, a return to the star the first ending at p <= 0, a jam the first ending at or past
    the contact and a snap the first ending at or past it (no event location, so all are late by
    up to dt)."""
    if not (is_finite_number(dt) and 0 < dt <= horizon_s):
        raise ValueError(f"dt must be in (0, {horizon_s}] s, got {dt}")
    name = f"RK4 dt={dt:g}"
    stalled = _stalled_at_star(model, name, horizon_s)
    if stalled is not None:
        return stalled
    counter = [0]
    rhs = _right_hand_side(model, counter)
    t, y = 0.0, np.zeros(STATE)
    times, states = [t], [y]
    latched = jam = False
    snapped_s = math.inf
    while t < horizon_s:
        k1 = rhs(t, y)
        k2 = rhs(t + dt / 2, y + dt / 2 * k1)
        k3 = rhs(t + dt / 2, y + dt / 2 * k2)
        k4 = rhs(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        if not np.all(np.isfinite(y)):
            raise FloatingPointError(f"fixed-step RK4 diverged at t = {t:.6g} s with dt = {dt:g} s")
        times.append(t)
        states.append(y)
        if model.snap_progress is not None and y[0] >= model.snap_progress:
            model, snapped_s = model.snapped(), t
            rhs = _right_hand_side(model, counter)
        jam = model.contact_progress is not None and y[0] >= model.contact_progress
        if y[0] >= 1.0 or y[0] <= 0.0 or jam:
            latched = y[0] >= 1.0 and not jam
            break
    states = np.array(states)
    return _history(model, name, times, states.T, latched, counter[0], horizon_s, jam, snapped_s)


@dataclass(frozen=True)
class DynamicsMethod:
    """One way to integrate a release step."""

    name: str
    summary: str
    integrate: Callable[[ReleaseStepModel], ReleaseHistory]


def event_located(solver: str, rtol: float) -> Callable[[ReleaseStepModel], ReleaseHistory]:
    """Integration by `solver` at `rtol` (atol = rtol / 100) with the latch and kinks as events."""
    return lambda model: integrate_with_events(model, solver, rtol=rtol, atol=rtol * 1e-2)


def _fixed(dt: float):
    return lambda model: integrate_fixed_step(model, dt)


FIXED_STEPS_S = (1e-4, 1e-3, 1e-2)
DEFAULT_DYNAMICS_METHOD = "explicit-rk45-events"
REFERENCE_DYNAMICS = DynamicsMethod("reference-dop853", "DOP853 rtol 1e-12, events", event_located("DOP853", 1e-12))
"""Tightened-tolerance solution every dynamics method is measured against."""

DYNAMICS_METHODS: dict[str, DynamicsMethod] = {m.name: m for m in [
    DynamicsMethod(DEFAULT_DYNAMICS_METHOD, "explicit adaptive RK45 (rtol 1e-8), latch and kinks as events",
                   event_located("RK45", 1e-8)),
    DynamicsMethod("implicit-radau-events", "implicit adaptive Radau IIA (rtol 1e-8), latch and kinks as events",
                   event_located("Radau", 1e-8)),
    *(DynamicsMethod(f"explicit-rk4-fixed-{dt * 1e3:g}ms", f"fixed-step RK4, dt = {dt * 1e3:g} ms, latch at a step end",
                     _fixed(dt)) for dt in FIXED_STEPS_S),
]}


def dynamics_method(name: str) -> DynamicsMethod:
    """A dynamics method by name, or ValueError listing the valid names."""
    if name not in DYNAMICS_METHODS:
        raise ValueError(f"unknown dynamics method {name!r}; choose one of {', '.join(DYNAMICS_METHODS)}")
    return DYNAMICS_METHODS[name]
