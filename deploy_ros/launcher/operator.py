"""The launcher as operator (pure): which HOLDs `deploy-ros launch` resumes by itself.

A HOLD that the monitor's missing verdict caused (STALE or a silent monitor: a sensor hiccup, a
loaded machine) is resumed once the verdict has been OK again for `after_s`. Holds of an operator
(reason "operator: ...") and holds for a divergence (WARN/FATAL) are left to a person, or to
launcher.hold_timeout_s. The sequencer still decides: it refuses a resume the monitor does not allow.

The launcher signs as the operator with the run's operator key (`run_operator_key`).
"""
from __future__ import annotations

from pathlib import Path

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from deploy_ros.launcher.config import RUN_KEYSTORE
from deploy_ros.security.keys import OPERATOR, Keystore

OK, STALE = 0, 3
SILENT_AFTER_S = 1.0
"""No report for this long counts as a silent monitor."""
CAUSE_WINDOW_S = 2.0
"""A HOLD first seen within this long after the monitor was STALE or silent is taken as caused by it."""


class StaleHoldResumer:
    def __init__(self, after_s: float, retry_s: float = 1.0):
        self.after_s = after_s
        self.retry_s = retry_s
        self._last_no_verdict: float | None = None
        self._ok_since: float | None = None
        self._hold_is_stale: bool | None = None
        self._last_try = -float("inf")

    def update(self, now: float, held: bool, hold_reason: str, level: int | None,
               report_age_s: float) -> bool:
        """Feed the latest view; True when a resume should be requested now."""
        no_verdict = level is None or level == STALE or report_age_s > SILENT_AFTER_S
        if no_verdict:
            self._last_no_verdict = now
        verdict_ok = not no_verdict and level == OK
        self._ok_since = (self._ok_since if self._ok_since is not None else now) if verdict_ok else None
        if not held:
            self._hold_is_stale = None
            return False
        if self._hold_is_stale is None:
            self._hold_is_stale = (not hold_reason.startswith("operator:") and self._last_no_verdict is not None
                                   and now - self._last_no_verdict <= CAUSE_WINDOW_S)
        if not (self.after_s > 0 and self._hold_is_stale and self._ok_since is not None):
            return False
        if now - self._ok_since < self.after_s or now - self._last_try < self.retry_s:
            return False
        self._last_try = now
        return True


def run_operator_key(run_dir: Path) -> Ed25519PrivateKey | None:
    """The operator's private key of the run's keystore, None for a run without one (requests go
    unsigned); KeyFileError when the keystore is there but unusable."""
    directory = Path(run_dir) / RUN_KEYSTORE
    return Keystore.load(directory).private_key(OPERATOR) if directory.exists() else None
