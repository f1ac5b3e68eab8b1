"""Value checks shared by the pure cores: one rule and one wording for every
"must be finite and > 0" (or ">= 0") refusal of a dataclass field or setting.

No ROS here, so the mock hardware, the monitor and its evaluation use it as well as the node
shells (whose parameter check, deploy_ros.nodes.common.finite_positive, words it for a
parameter).
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Iterable, Mapping


def is_finite_number(value) -> bool:
    """A finite real number: an int or float (numpy's too), not a bool, NaN or infinity."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def require_finite(values: Mapping[str, object], *, allow_zero: bool = False) -> None:
    """ValueError for the first of `values` (name → value) that is not a finite number > 0
    (>= 0 with allow_zero), worded "<name> = <value!r> must be finite and > 0"."""
    for name, value in values.items():
        if not is_finite_number(value) or value < 0 or (value == 0 and not allow_zero):
            raise ValueError(f"{name} = {value!r} must be finite and {'>=' if allow_zero else '>'} 0")


def require_finite_fields(owner, names: Iterable[str] | None = None, *, allow_zero: bool = False) -> None:
    """require_finite over the attributes `names` of `owner` (every field of a dataclass when None),
    each named as the attribute."""
    if names is None:
        names = [field.name for field in dataclasses.fields(owner)]
    require_finite({name: getattr(owner, name) for name in names}, allow_zero=allow_zero)
