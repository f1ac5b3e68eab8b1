"""The monitor's /diagnostics entries: one overall status and one per arm, shaped like
diagnostic_msgs/DiagnosticStatus so the node shell copies them field for field."""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from deploy_ros.model.messages import DivergenceLevel
from deploy_ros.model.structure import ARMS
from deploy_ros.monitoring.monitor import MonitorStats, MonitorVerdict


class DiagnosticLevel(IntEnum):
    """diagnostic_msgs/DiagnosticStatus level constants."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


DIAGNOSTIC_LEVEL = {
    DivergenceLevel.OK: DiagnosticLevel.OK,
    DivergenceLevel.WARN: DiagnosticLevel.WARN,
    DivergenceLevel.FATAL: DiagnosticLevel.ERROR,
    DivergenceLevel.STALE: DiagnosticLevel.STALE,
}
"""Divergence level → diagnostic level."""


@dataclass(frozen=True)
class DiagnosticEntry:
    """diagnostic_msgs/DiagnosticStatus: level, name, message, hardware_id, and values as
    (key, value) string pairs (KeyValue)."""

    level: DiagnosticLevel
    name: str
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


def diagnostic_statuses(verdict: MonitorVerdict, stats: MonitorStats, name: str = "deploy_ros monitor",
                        hardware_id: str = "") -> list[DiagnosticEntry]:
    """The overall divergence status (verdict level and summary, counters), then one status
    per arm with the worst of its non-OK channel results."""
    overall = DiagnosticEntry(
        level=DIAGNOSTIC_LEVEL[verdict.level], name=f"{name}: divergence", message=verdict.summary,
        hardware_id=hardware_id, values=(
            ("level", DivergenceLevel(verdict.level).name),
            ("step_index", str(verdict.step_index)),
            ("step_settled", str(verdict.step_settled)),
            ("measurement_age_s", f"{verdict.measurement_age_s:.3f}"),
            ("samples_judged", str(stats.judged)),
            ("samples_unaligned", str(stats.unaligned)),
            ("inputs_rejected", str(stats.rejected)),
            ("last_rejection", stats.last_rejection),
        ))
    return [overall] + [_arm_status(verdict, arm, name, hardware_id) for arm in range(ARMS)]


def _arm_status(verdict: MonitorVerdict, arm: int, name: str, hardware_id: str) -> DiagnosticEntry:
    diverging = [result for result in verdict.channels if result.arm == arm and result.level != DivergenceLevel.OK]
    if verdict.level == DivergenceLevel.STALE:
        level, message = DiagnosticLevel.STALE, "no verdict: data stale"
    elif not diverging:
        level, message = DiagnosticLevel.OK, "within thresholds"
    else:
        worst = diverging[0]
        level = DIAGNOSTIC_LEVEL[worst.level]
        message = (f"{worst.channel} square {worst.square}: residual {worst.residual:+.3g} "
                   f"over {worst.threshold:.3g} ({worst.detector})")
    return DiagnosticEntry(level=level, name=f"{name}: arm {arm}", message=message, hardware_id=hardware_id,
                           values=(("channels_diverging", str(len(diverging))),))
