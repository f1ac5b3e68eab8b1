"""Who may say what: one Ed25519 key pair per principal, derived from the run's master key, and
the keystore directory that hands each node only its own private keys.

A principal is a sender of signed messages: the sequencer (commands, sequence state), the
monitor (verdicts), the predictor (expected configuration), the structure sensor (measured
configuration), the coil mechanism, the operator (requests that move a deployment forward) and
each hairpin actuator by its id. Private key of principal p: the Ed25519 key whose 32-byte seed
is HMAC-SHA256(master, "deploy_ros/principal/v1" 0 p). Signatures are asymmetric so that a
receiver holds only public keys: a compromised actuator can sign for itself, never for another
actuator, the monitor or the sequencer, and no verifier can forge what it checks.

Keystore (a directory, mode 0700): PUBLIC_KEYS_FILE (YAML, principal: hex public key, every
principal of the run) and `<principal>.key` (the raw 32-byte seed, mode 0600) for each. The
master key is used once, to create the keystore, and is not written. A node is given the
directory and loads the private keys of the principals it speaks for. A keystore may hold the
private keys of only some of its principals (`create_keystore(private=...)`): deploy-ros provision
gives each host one with the keys of its own nodes, so no machine holds every private key.
"""
from __future__ import annotations

import hashlib
import hmac
import os
import re
import secrets
import stat
from pathlib import Path
from typing import Iterable

import yaml
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

SEQUENCER = "sequencer"
MONITOR = "monitor"
PREDICTOR = "predictor"
SENSOR = "sensor"
COIL_MECHANISM = "coil_mechanism"
OPERATOR = "operator"
FIXED_PRINCIPALS = (SEQUENCER, MONITOR, PREDICTOR, SENSOR, COIL_MECHANISM, OPERATOR)
"""Every principal but the hairpin actuators, which are named by their actuator ids."""

PUBLIC_KEYS_FILE = "public_keys.yaml"
SEED_BYTES = 32
SIGNATURE_BYTES = 64
MASTER_KEY_BYTES = 32
_PRINCIPAL = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")
_DERIVATION_LABEL = b"deploy_ros/principal/v1\0"


class KeyFileError(ValueError):
    """A key file or keystore cannot be used; the message says why and what to do."""


def check_principal(principal: str) -> str:
    """The principal name if it is usable as a file name (letter, then letters, digits, _)."""
    if not isinstance(principal, str) or not _PRINCIPAL.match(principal):
        raise ValueError(f"principal {principal!r} must be a letter then up to 63 letters, digits or _")
    return principal


def derive_private_key(master: bytes, principal: str) -> Ed25519PrivateKey:
    """The principal's private key: its seed is HMAC-SHA256(master, label 0 principal)."""
    if len(master) < MASTER_KEY_BYTES:
        raise ValueError(f"master key of {len(master)} bytes is shorter than {MASTER_KEY_BYTES}")
    seed = hmac.new(master, _DERIVATION_LABEL + check_principal(principal).encode(), hashlib.sha256).digest()
    return Ed25519PrivateKey.from_private_bytes(seed)


def public_bytes(key: Ed25519PublicKey) -> bytes:
    return key.public_bytes(Encoding.Raw, PublicFormat.Raw)


def sign(key: Ed25519PrivateKey, label: bytes, body: bytes) -> bytes:
    """Signature of `body` under the domain `label` (a message type and version)."""
    return key.sign(label + b"\0" + body)


def verify(key: Ed25519PublicKey, label: bytes, body: bytes, signature: bytes) -> bool:
    try:
        key.verify(bytes(signature), label + b"\0" + body)
    except InvalidSignature:
        return False
    return True


def create_keystore(directory: Path, principals: Iterable[str], master: bytes | None = None,
                    private: Iterable[str] | None = None) -> Path:
    """A new keystore for `principals` (the fixed ones are always added), derived from `master`
    (a fresh random one if None, then forgotten): every public key, and the private keys of
    `private` (None: of every principal). Refuses an existing directory."""
    master = secrets.token_bytes(MASTER_KEY_BYTES) if master is None else master
    names = sorted(set(FIXED_PRINCIPALS) | {check_principal(p) for p in principals})
    written = set(names) if private is None else set(private)
    if written - set(names):
        raise ValueError(f"private keys of principals the keystore does not have: {sorted(written - set(names))}")
    directory = Path(directory)
    directory.mkdir(mode=0o700)
    public = {}
    for name in names:
        key = derive_private_key(master, name)
        public[name] = public_bytes(key.public_key()).hex()
        if name not in written:
            continue
        descriptor = os.open(directory / f"{name}.key", os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(descriptor, "wb") as key_file:
            key_file.write(key.private_bytes_raw())
    (directory / PUBLIC_KEYS_FILE).write_text(yaml.safe_dump(public, sort_keys=True))
    return directory


def load_secret(path: Path, size: int) -> bytes:
    """The bytes of a secret file; KeyFileError unless it is a regular file of exactly `size`
    bytes with no group or other permission (failing closed, as OpenSSH refuses a loose key)."""
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise KeyFileError(f"key file {path} does not exist") from None
    except OSError as error:
        raise KeyFileError(f"key file {path} cannot be opened: {error.strerror}") from None
    with os.fdopen(descriptor, "rb") as key_file:
        info = os.fstat(key_file.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise KeyFileError(f"key file {path} is not a regular file")
        if stat.S_IMODE(info.st_mode) & 0o077:
            raise KeyFileError(f"key file {path} has mode {stat.S_IMODE(info.st_mode):04o}: group/other "
                               f"permissions are not allowed; run chmod 600 {path}")
        secret = key_file.read(size + 1)
    if len(secret) != size:
        raise KeyFileError(f"key file {path} holds {len(secret)} bytes; {size} expected")
    return secret


class Keystore:
    """The public keys of every principal of a run and, on demand, the private key of one."""

    def __init__(self, directory: Path, public: dict[str, Ed25519PublicKey]):
        self.directory = Path(directory)
        self._public = public

    @classmethod
    def load(cls, directory: str | Path) -> "Keystore":
        """The keystore in `directory`; KeyFileError if it or its public key list is unusable."""
        directory = Path(directory)
        if not directory.is_dir():
            raise KeyFileError(f"keystore {directory} is not a directory")
        listing = directory / PUBLIC_KEYS_FILE
        try:
            document = yaml.safe_load(listing.read_text())
        except (OSError, yaml.YAMLError) as error:
            raise KeyFileError(f"keystore {directory}: cannot read {PUBLIC_KEYS_FILE}: {error}") from None
        if not isinstance(document, dict) or not document:
            raise KeyFileError(f"keystore {directory}: {PUBLIC_KEYS_FILE} is not a map principal: public key")
        public = {}
        for name, value in document.items():
            try:
                public[check_principal(name)] = Ed25519PublicKey.from_public_bytes(bytes.fromhex(str(value)))
            except ValueError as error:
                raise KeyFileError(f"keystore {directory}: public key of {name!r}: {error}") from None
        return cls(directory, public)

    @property
    def principals(self) -> frozenset[str]:
        return frozenset(self._public)

    def public_key(self, principal: str) -> Ed25519PublicKey | None:
        """The principal's public key, None for a principal the run does not have."""
        return self._public.get(principal)

    def private_key(self, principal: str) -> Ed25519PrivateKey:
        """The principal's private key from `<principal>.key`; KeyFileError if it is missing,
        loose or does not match the public key listed for the principal."""
        if check_principal(principal) not in self._public:
            raise KeyFileError(f"keystore {self.directory} has no principal {principal!r}")
        path = self.directory / f"{principal}.key"
        if not os.path.lexists(path):
            raise KeyFileError(f"keystore {self.directory} holds no private key of {principal!r} ({path.name}): "
                               f"a node runs only from a keystore with its own key (deploy-ros provision "
                               f"gives each host the keys of its own nodes)")
        key = Ed25519PrivateKey.from_private_bytes(load_secret(path, SEED_BYTES))
        if public_bytes(key.public_key()) != public_bytes(self._public[principal]):
            raise KeyFileError(f"keystore {self.directory}: {principal}.key does not match its public key")
        return key
