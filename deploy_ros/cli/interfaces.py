"""`deploy-ros interfaces`: print the topic table (topics, services, action, QoS)."""

import json
from dataclasses import asdict

from deploy_ros.cli import InputError
from deploy_ros.model import topics

KINDS = ("topics", "services", "actions")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "interfaces", help="print every topic, service and action with type and QoS",
        description="Print the topic table of deploy_ros (docs/interfaces.md has the "
                    "rationale and the message definitions).")
    parser.add_argument("--kind", choices=KINDS, action="append",
                        help="only this kind (repeatable); default: all")
    parser.add_argument("--name", help="only the topic, service or action of this name")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.set_defaults(func=run)


def _items(kinds, name):
    selected = {kind: [item for item in getattr(topics, kind.upper())
                       if name is None or item.name == name]
                for kind in kinds}
    if name is not None and not any(selected.values()):
        known = sorted(item.name for kind in kinds for item in getattr(topics, kind.upper()))
        raise InputError("--name", f"no {'/'.join(kinds)} named {name!r}; known: "
                         + ", ".join(known))
    return {kind: items for kind, items in selected.items() if items}


def _row(item):
    if isinstance(item, topics.Topic):
        qos = f"{item.qos.reliability}/{item.qos.durability}/{item.qos.depth}"
        return (item.name, item.type, qos,
                ", ".join(item.publishers) + " -> " + ", ".join(item.subscribers))
    return (item.name, item.type, "ros defaults", item.server + " <- " + ", ".join(item.clients))


def run(args) -> int:
    selected = _items(args.kind or KINDS, args.name)
    if args.json:
        print(json.dumps({kind: [asdict(item) for item in items]
                          for kind, items in selected.items()}, indent=2))
        return 0
    for kind, items in selected.items():
        rows = [_row(item) for item in items]
        widths = [max(len(row[i]) for row in rows) for i in range(3)]
        print(f"{kind}:")
        for row in rows:
            print("  " + "  ".join(cell.ljust(w) for cell, w in zip(row, widths)) + "  " + row[3])
    return 0
