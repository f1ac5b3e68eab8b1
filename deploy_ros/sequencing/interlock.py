"""The monitor interlock: the sequencer's view of the monitor's verdict, and whether ARM and
FIRE may go out on it.

It keeps the newest accepted DivergenceReport and the steady time it arrived. The verdict as the
sequencer sees it is the report's level, or STALE when the monitor has been silent, or its
measurements old, for longer than `timeout_s` (before any report: once a run has waited that
long). ARM and FIRE need a report, and a verdict neither STALE nor FATAL.
"""
from __future__ import annotations


from deploy_ros.model.messages import DivergenceLevel, DivergenceReport
from deploy_ros.model.validation import is_finite_number
from deploy_ros.sequencing.checks import check_stamp, is_integer, require


class MonitorInterlock:
    """The monitor's newest report and verdict; times are steady readings, stamps stamp readings."""

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.report: DivergenceReport | None = None
        self.received_at: float | None = None
        self._reported = DivergenceLevel.OK  # the verdict last told of (changed)

    def check(self, report: DivergenceReport, now_stamp: float, future_tolerance_s: float) -> None:
        """Refuse (Rejected) a malformed report, or one stamped in the future, stale or not after the last."""
        require(isinstance(report, DivergenceReport), f"not a DivergenceReport: {report!r}")
        require(is_finite_number(report.stamp_s),
                f"report stamp {report.stamp_s!r} is not finite")
        require(is_integer(report.level) and report.level in tuple(DivergenceLevel),
                f"report level {report.level!r} is not a level")
        require(is_integer(report.step_index) and report.step_index >= 0,
                f"report step_index {report.step_index!r} is not a step index")
        require(isinstance(report.step_settled, bool), f"report step_settled {report.step_settled!r} is not a bool")
        require(is_finite_number(report.measurement_age_s)
                and report.measurement_age_s >= 0,
                f"report measurement_age_s {report.measurement_age_s!r} is not a finite age")
        require(isinstance(report.summary, str), "report summary is not a string")
        check_stamp("report", report.stamp_s, now_stamp, future_tolerance_s, oldest=now_stamp - self.timeout_s,
                    previous=None if self.report is None else self.report.stamp_s)

    def accept(self, report: DivergenceReport, now: float) -> None:
        self.report, self.received_at = report, now

    def condition(self, now: float, run_started_at: float | None) -> DivergenceLevel:
        """The verdict at `now`: STALE also when silent or measurements old (before any report,
        once the run started longer than the timeout ago)."""
        if self.received_at is None:
            since = run_started_at if run_started_at is not None else now
            return DivergenceLevel.STALE if now - since > self.timeout_s else DivergenceLevel.OK
        if now - self.received_at > self.timeout_s or self.report.measurement_age_s > self.timeout_s:
            return DivergenceLevel.STALE
        return DivergenceLevel(self.report.level)

    def description(self, now: float) -> str:
        """Why the verdict at `now` is what it is, for hold and abort reasons."""
        if self.received_at is None:
            return "no monitor report received"
        age = now - self.received_at
        if age > self.timeout_s:
            return f"monitor silent for {age:.3g} s (timeout {self.timeout_s:g} s)"
        if self.report.measurement_age_s > self.timeout_s:
            return (f"newest measurement {self.report.measurement_age_s:.3g} s old "
                    f"(timeout {self.timeout_s:g} s)")
        level = DivergenceLevel(self.report.level).name
        return f"monitor {level}" + (f": {self.report.summary}" if self.report.summary else "")

    def problem(self, now: float, run_started_at: float | None) -> str:
        """Why ARM/FIRE may not go out at `now` ("" when they may)."""
        if self.received_at is None:
            return "no monitor report received"
        if self.condition(now, run_started_at) in (DivergenceLevel.STALE, DivergenceLevel.FATAL):
            return self.description(now)
        return ""

    def changed(self, now: float, run_started_at: float | None) -> DivergenceLevel | None:
        """The verdict at `now` if it differs from the one last returned here, else None."""
        condition = self.condition(now, run_started_at)
        if condition == self._reported:
            return None
        self._reported = condition
        return condition

    def settled(self, step_index: int, step_started_at: float, now: float, run_started_at: float | None) -> bool:
        """Whether a report made during the step says it has settled, on a verdict of OK or WARN."""
        report = self.report
        return (report is not None and report.step_settled and report.step_index == step_index
                and self.received_at >= step_started_at
                and self.condition(now, run_started_at) in (DivergenceLevel.OK, DivergenceLevel.WARN))

    def start_problem(self, now: float, run_started_at: float | None, step_index: int) -> str:
        """Why a start at `now` at step `step_index` would be held at once ("" when not): a verdict
        an ARM could go out on, about that step."""
        problem = self.problem(now, run_started_at)
        if problem:
            return problem
        if self.report.step_index != step_index:
            return f"the monitor judges step {self.report.step_index}; the sequence begins at step {step_index}"
        return ""
