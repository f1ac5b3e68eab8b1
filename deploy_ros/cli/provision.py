"""`deploy-ros provision CONFIG --out DIR`: the keys of a deployment across hosts, one keystore per
host of launcher.hosts. DIR/<host>/keys holds every principal's public key and the private keys of
that host's principals only (its nodes', and the operator's on the host with the launcher), all
derived from one fresh master key that is then forgotten. Copy each directory to its machine and
start that host with `deploy-ros launch CONFIG --host <host> --keys DIR/<host>/keys`.

Exit status: 0 written; 2 bad configuration or a keystore that exists already (nothing is written).
"""
from __future__ import annotations

from deploy_ros.cli import InputError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "provision", help="write one keystore per host: each host only the private keys of its own nodes",
        description="Write DIR/<host>/keys for every host of the launch configuration's launcher.hosts: every "
                    "public key, and the private keys of the principals that run on that host only.")
    parser.add_argument("config", metavar="CONFIG", help="launch configuration with launcher.hosts")
    parser.add_argument("--out", metavar="DIR", required=True, help="directory for the hosts' keystores")
    parser.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from deploy_ros.launcher.config import (
        LaunchConfigError, host_principals, load_launch_config, provision, run_principals)

    try:
        config = load_launch_config(args.config)
        stores = provision(config, Path(args.out))
    except LaunchConfigError as error:
        raise InputError("CONFIG", str(error)) from None
    except FileExistsError as error:
        raise InputError("--out", str(error)) from None
    everyone = run_principals(config)
    held = set()
    for host in config.hosts:
        own = sorted(host_principals(config, host))
        held.update(own)
        print(f"{stores[host.name]}: private keys of {', '.join(own) or 'no principal'}; "
              f"public keys of all {len(everyone)} principals")
    if everyone - held:
        print(f"no host holds the private keys of {', '.join(sorted(everyone - held))}: no node of the "
              f"configuration signs as them, and no message can be signed as them")
    return 0
