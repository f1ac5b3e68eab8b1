"""Per-principal keys derived from a master key, the keystore, and signed topic messages
(signature, counter, freshness), on bytes as the node shells pass them."""
import os

import pytest

from deploy_ros.security.keys import (
    FIXED_PRINCIPALS, MONITOR, PUBLIC_KEYS_FILE, SEQUENCER, KeyFileError, Keystore, create_keystore,
    derive_private_key, public_bytes)
from deploy_ros.security.messages import CheckBudget, Signer, Verifier
from security_harness import check

MASTER = bytes(range(32))
LABEL = b"deploy_ros/ActuatorAck/v1"


@pytest.fixture
def keystore(tmp_path):
    return Keystore.load(create_keystore(tmp_path / "keys", ["set1_arm0", "set1_arm1"], MASTER))


def test_keys_are_derived_per_principal_and_deterministic():
    first = public_bytes(derive_private_key(MASTER, "set1_arm0").public_key())
    assert first == public_bytes(derive_private_key(MASTER, "set1_arm0").public_key())
    assert first != public_bytes(derive_private_key(MASTER, "set1_arm1").public_key())
    assert first != public_bytes(derive_private_key(bytes(32), "set1_arm0").public_key())
    with pytest.raises(ValueError, match="shorter"):
        derive_private_key(b"short", SEQUENCER)
    with pytest.raises(ValueError, match="principal"):
        derive_private_key(MASTER, "../etc/passwd")


def test_keystore_holds_every_principal_private_to_its_owner(tmp_path, keystore):
    directory = keystore.directory
    assert os.stat(directory).st_mode & 0o777 == 0o700
    assert keystore.principals == set(FIXED_PRINCIPALS) | {"set1_arm0", "set1_arm1"}
    for principal in keystore.principals:
        assert os.stat(directory / f"{principal}.key").st_mode & 0o777 == 0o600
        assert public_bytes(keystore.private_key(principal).public_key()) == public_bytes(keystore.public_key(principal))
    assert not (directory / "master.key").exists()
    assert MASTER not in b"".join(path.read_bytes() for path in directory.iterdir())
    with pytest.raises(FileExistsError):
        create_keystore(directory, [])


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / "monitor.key").chmod(0o644), "chmod 600"),
    (lambda d: (d / "monitor.key").write_bytes(b"x" * 31), "holds 31 bytes"),
    (lambda d: (d / "monitor.key").write_bytes(bytes(32)), "does not match its public key"),
    (lambda d: (d / "monitor.key").unlink(), "holds no private key of .monitor. \\(monitor.key\\)"),
])
def test_damaged_private_keys_are_refused(keystore, damage, message):
    damage(keystore.directory)
    with pytest.raises(KeyFileError, match=message):
        keystore.private_key(MONITOR)


def test_unusable_keystores_are_refused(tmp_path):
    with pytest.raises(KeyFileError, match="not a directory"):
        Keystore.load(tmp_path / "none")
    (tmp_path / "empty").mkdir()
    with pytest.raises(KeyFileError, match=PUBLIC_KEYS_FILE):
        Keystore.load(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / PUBLIC_KEYS_FILE).write_text("monitor: zz\n")
    with pytest.raises(KeyFileError, match="public key of 'monitor'"):
        Keystore.load(bad)


def test_keystore_names_no_unknown_principal(keystore):
    assert keystore.public_key("set9_arm0") is None
    with pytest.raises(KeyFileError, match="no principal"):
        keystore.private_key("set9_arm0")


def _signed(keystore, principal, body=b"body", clock=None):
    signer = Signer(keystore.private_key(principal), LABEL, **({"clock_ns": clock} if clock else {}))
    counter = signer.next_counter()
    return counter, signer.sign(body + counter.to_bytes(8, "little"))


def test_verifier_accepts_its_senders_message_once(keystore):
    verifier = Verifier(keystore, LABEL)
    counter, signature = _signed(keystore, "set1_arm0")
    body = b"body" + counter.to_bytes(8, "little")
    assert check(verifier, "set1_arm0", counter, 100.0, 100.0, body, signature) is None
    verifier.accept("set1_arm0", counter)
    assert "replayed" in check(verifier, "set1_arm0", counter, 100.0, 100.0, body, signature)


@pytest.mark.parametrize("case, reason", [
    ("another actuator's key", "not set1_arm0's"),
    ("the sequencer's key", "not set1_arm0's"),
    ("unsigned", "carries no signature"),
    ("unknown sender", "not a principal"),
    ("another message type", "not set1_arm0's"),
    ("stale", "stale"),
    ("future", "in the future"),
])
def test_verifier_refuses_and_changes_nothing(keystore, case, reason):
    verifier = Verifier(keystore, LABEL, future_tolerance_s=0.5, max_age_s=30.0)
    signer = {"another actuator's key": "set1_arm1", "the sequencer's key": SEQUENCER}.get(case, "set1_arm0")
    counter, signature = _signed(keystore, signer)
    body, stamp, principal = b"body" + counter.to_bytes(8, "little"), 100.0, "set1_arm0"
    if case == "unsigned":
        signature = b""
    elif case == "unknown sender":
        principal = "set9_arm0"
    elif case == "another message type":
        signature = Signer(keystore.private_key("set1_arm0"), b"deploy_ros/ActuatorStatus/v1").sign(body)
    elif case == "stale":
        stamp = 60.0
    elif case == "future":
        stamp = 100.6
    assert reason in check(verifier, principal, counter, stamp, 100.0, body, signature)
    good_counter, good = _signed(keystore, "set1_arm0")
    good_body = b"body" + good_counter.to_bytes(8, "little")
    assert check(verifier, "set1_arm0", good_counter, 100.0, 100.0, good_body, good) is None


def test_counters_grow_across_a_restart_and_past_another_key_holder():
    ticks = iter([1_000, 1_000, 1_000, 5_000, 5_000])
    key = derive_private_key(MASTER, MONITOR)
    signer = Signer(key, LABEL, clock_ns=lambda: next(ticks))
    assert [signer.next_counter() for _ in range(3)] == [1_000, 1_001, 1_002]  # never repeats
    restarted = Signer(key, LABEL, clock_ns=lambda: next(ticks))
    assert restarted.next_counter() == 5_000  # after the old run's counters
    assert restarted.next_counter() == 5_001


def test_the_check_budget_lets_a_burst_through_then_its_rate():
    budget = CheckBudget(rate_hz=100.0, burst=10.0)
    assert sum(budget.allow(0.0) for _ in range(50)) == 10  # a flood at one instant: the burst only
    assert sum(budget.allow(0.0 + i * 0.001) for i in range(1, 1001)) in range(99, 102)  # 1 s at 1 kHz: ~100
    assert budget.allow(5.0)  # refilled
