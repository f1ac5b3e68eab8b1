"""The launcher as operator: it signs with the run's operator key (`run_operator_key`).

It resumes no HOLD by itself: a hold for lost liveness (the monitor STALE or silent, an actuator
silent) the sequencer ends by itself once everything is heard again (docs/sequencer.md,
"Liveness"); any other is left to a person, or to launcher.hold_timeout_s.
"""
from __future__ import annotations

from pathlib import Path

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from deploy_ros.launcher.config import RUN_KEYSTORE
from deploy_ros.security.keys import OPERATOR, Keystore

def run_operator_key(run_dir: Path) -> Ed25519PrivateKey | None:
    """The operator's private key of the run's keystore, None for a run without one (requests go
    unsigned); KeyFileError when the keystore is there but unusable."""
    directory = Path(run_dir) / RUN_KEYSTORE
    return Keystore.load(directory).private_key(OPERATOR) if directory.exists() else None
