"""Read the structure's description (config/*.yaml, ROS parameter format) into a Module."""
from __future__ import annotations

from pathlib import Path

import yaml

from deploy_ros.model.files import config_path

from .module import Module, ReleaseStep, SquareLoop, scheme_from_groups
from .section import LongeronSection
from .strip import GeometryError

DEFAULT_STRUCTURE = config_path("prototype_1p7m.yaml")

_LIST_KEYS = ("longer_longeron_m", "strip_width_m", "fold_location", "inner_fold_location")
_SECTION_KEYS = ("flange_arc_length_m", "flange_subtended_angle_rad")


def structure_parameters(path: str | Path) -> dict:
    """The `structure.*` parameters of a ROS parameter file (first node section that has them)."""
    return structure_section(path)["structure"]


def structure_section(path: str | Path) -> dict:
    """The ros__parameters of the first node section of a parameter file that has `structure`."""
    try:
        document = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise GeometryError(f"cannot read structure file {path}: {error}") from None
    for section in (document or {}).values():
        params = (section or {}).get("ros__parameters", {}) if isinstance(section, dict) else {}
        if "structure" in params:
            return params
    raise GeometryError(f"{path}: no ros__parameters.structure section")


def module_from_parameters(params: dict) -> Module:
    """Build and validate a Module from `structure.*` parameters (see config/prototype_1p7m.yaml)."""
    missing = [k for k in (*_LIST_KEYS[:3], "joint_spacing_m", "attachment_height_m", *_SECTION_KEYS)
               if k not in params]
    if missing:
        raise GeometryError(f"structure parameters missing: {', '.join(missing)}")
    lists = {k: [float(v) for v in params.get(k, [])] for k in _LIST_KEYS}
    n = len(lists["longer_longeron_m"])
    if "n_squares" in params and params["n_squares"] != n:
        raise GeometryError(f"structure.n_squares = {params['n_squares']} does not match the geometry: "
                            f"structure.longer_longeron_m lists {n} squares")
    inner = lists["inner_fold_location"] or [-1.0] * n
    for key, values in (*lists.items(), ("inner_fold_location", inner)):
        if key != "inner_fold_location" or lists["inner_fold_location"]:
            if len(values) != n:
                raise GeometryError(f"structure.{key} has {len(values)} entries, expected {n} (one per square)")
    squares = []
    for k in range(n):
        L1, b = lists["longer_longeron_m"][k], lists["strip_width_m"][k]
        for key, frac in (("fold_location", lists["fold_location"][k]), ("inner_fold_location", inner[k])):
            if key == "inner_fold_location" and frac < 0:
                continue
            if not frac >= 0:
                raise GeometryError(f"structure.{key}[{k}] must be >= 0 (0 = centre, 1 = tip of L2; beyond 1 the "
                                    f"fold crosses the diagonal batten), got {frac}")
        half_l2 = (L1 - 2 * b) / 2
        d_inner = None if inner[k] < 0 else inner[k] * half_l2
        squares.append(SquareLoop(L1, b, lists["fold_location"][k] * half_l2, d_inner))
    section = LongeronSection(*(params[key] for key in _SECTION_KEYS))
    return Module(tuple(squares), float(params["joint_spacing_m"]), float(params["attachment_height_m"]), section)


def parse_scheme(text: str, n_squares: int | None = None) -> tuple[ReleaseStep, ...]:
    """Parse "1|2,3" (groups separated by |, squares numbered from the innermost, 1)."""
    groups = []
    for j, part in enumerate(str(text).split("|")):
        try:
            group = [int(s) for s in part.split(",") if s.strip()]
        except ValueError:
            raise GeometryError(f"release scheme {text!r}: group {j + 1} is not a list of square numbers") from None
        if not group:
            raise GeometryError(f"release scheme {text!r}: group {j + 1} is empty")
        groups.append(group)
    for group in groups:
        for square in group:
            if n_squares is not None and not 1 <= square <= n_squares:
                raise GeometryError(f"release scheme {text!r}: unknown square {square} (squares are 1..{n_squares})")
        if len(set(group)) != len(group):
            raise GeometryError(f"release scheme {text!r}: a square is repeated within a group")
    return scheme_from_groups(groups)


def load_structure(path: str | Path = DEFAULT_STRUCTURE) -> tuple[Module, tuple[ReleaseStep, ...]]:
    """The module and its release scheme from a structure file; validated, or GeometryError."""
    params = structure_parameters(path)
    module = module_from_parameters(params)
    scheme = parse_scheme(params.get("release_scheme", "|".join(str(k) for k in range(1, module.n + 1))), module.n)
    module.check_scheme(scheme)
    return module, scheme
