"""`deploy-ros predict`: one half-strip configuration, as JSON, for other tools to call."""
from __future__ import annotations

import json

import numpy as np

from deploy_ros.cli import InputError
from deploy_ros.kinematics import strip as k
from deploy_ros.model.validation import is_finite_number

POINT_KEYS = {"partial": k.POINT_NAMES, "full": k.POINT_NAMES[:6]}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "predict", help="configuration of one half-strip (kinematic model)",
        description="Key points and fold angles of one half-strip in the paper's frame (metres, degrees).")
    for name, text in (("--L1", "longer longeron length, m"), ("--b", "strip width, m"),
                       ("--d1", "inner fold distance from the strip centre, m"),
                       ("--d2", "outer fold distance from the strip centre, m")):
        parser.add_argument(name, type=float, required=True, help=text)
    parser.add_argument("--phase", choices=("partial", "full"), required=True)
    given = parser.add_mutually_exclusive_group(required=True)
    given.add_argument("--size", type=float, help="normalized deployed size d/d_f")
    given.add_argument("--angle", type=float, help="released fold's interior angle, degrees (180 = flat)")
    parser.add_argument("--json", action="store_true", help="print JSON (the only output format)")
    parser.set_defaults(func=run)


def _geometry(args) -> k.StripGeometry:
    for name in ("L1", "b", "d1", "d2"):
        value = getattr(args, name)
        if not is_finite_number(value):
            raise InputError(f"--{name}", f"must be a finite number, got {value}")
    if args.d1 >= args.d2:
        raise InputError("--d1", f"must be < --d2 ({args.d2:g} m), got {args.d1:g} m")
    try:
        return k.StripGeometry(args.L1, args.b, args.d1, args.d2)
    except k.GeometryError as error:
        param = "--" + str(error).split()[0] if str(error).split()[0] in ("L1", "b", "d1", "d2") else "geometry"
        raise InputError(param, str(error)) from None


def predict(args) -> dict:
    """The contract's JSON object for the parsed arguments."""
    geom = _geometry(args)
    try:
        if args.size is not None:
            fn = k.partial_from_size if args.phase == "partial" else k.full_from_size
            state = fn(geom, args.size)
        else:
            fn = k.partial_from_angle if args.phase == "partial" else k.full_from_angle
            state = fn(geom, np.radians(args.angle))
    except k.GeometryError:
        param = "--size" if args.size is not None else "--angle"
        low, high = ((geom.star_size, geom.partial_end_size) if args.phase == "partial"
                     else (geom.partial_end_size, 1.0))
        if args.size is None:
            raise InputError(param, f"must be in [{k.STAR_FOLD_DEG:g}, {k.FLAT_FOLD_DEG:g}] degrees, got {args.angle}") from None
        raise InputError(param, f"must be in [{low:.9g}, {high:.9g}] for the {args.phase} phase of this geometry, got {args.size}") from None
    names = POINT_KEYS[args.phase]
    out = {
        "points": {name: state.points[k.POINT_NAMES.index(name)].tolist() for name in names},
        "folds_deg": {"B'E'": float(np.degrees(state.inner_fold)), "BE": float(np.degrees(state.outer_fold))},
        "d_over_df": float(state.size),
    }
    if args.phase == "full":
        out["phi_deg"] = float(np.degrees(state.phi))
    return out


def run(args) -> int:
    print(json.dumps(predict(args)))
    return 0
