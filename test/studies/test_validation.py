"""The shared check of finite, positive (or non-negative) settings, and the cores that use it:
every refusal names the field and its value in one wording."""
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from deploy_ros.mock.coil import CoilConfig
from deploy_ros.mock.hairpin import HairpinConfig, HairpinFaults
from deploy_ros.model.validation import is_finite_number, require_finite, require_finite_fields
from deploy_ros.monitoring.monitor import MonitorConfig
from deploy_ros.security.auth import CommandGate
from deploy_ros.studies.monitor_evaluation import Scenario


@pytest.mark.parametrize("value", [1, 2.5, np.float64(0.1), np.int32(3), 1e300])
def test_finite_positive_numbers_pass(value):
    assert is_finite_number(value)
    require_finite({"x": value})
    require_finite({"x": value}, allow_zero=True)


@pytest.mark.parametrize("value", [0, 0.0, -1.0, math.nan, math.inf, -math.inf, True, "1.0", None])
def test_anything_else_is_refused_naming_the_field_and_value(value):
    with pytest.raises(ValueError, match=rf"^x = {re.escape(repr(value))} must be finite and > 0$"):
        require_finite({"x": value})


def test_zero_passes_only_when_allowed():
    require_finite({"x": 0.0}, allow_zero=True)
    with pytest.raises(ValueError, match=r"^y = -0.5 must be finite and >= 0$"):
        require_finite({"x": 0.0, "y": -0.5, "z": -1.0}, allow_zero=True)  # the first bad one


@dataclass(frozen=True)
class Settings:
    period_s: float = 1.0
    delay_s: float = 0.0


def test_fields_of_a_dataclass_every_one_or_those_named():
    with pytest.raises(ValueError, match=r"^delay_s = 0.0 must be finite and > 0$"):
        require_finite_fields(Settings())
    require_finite_fields(Settings(), ("period_s",))
    require_finite_fields(Settings(), allow_zero=True)


@pytest.mark.parametrize("make, message", [
    (lambda: CoilConfig(drum_radius_m=math.nan), "drum_radius_m = nan must be finite and > 0"),
    (lambda: CoilConfig(future_tolerance_s=0.0), "future_tolerance_s = 0.0 must be finite and > 0"),
    (lambda: MonitorConfig(history_s=-1.0), "history_s = -1.0 must be finite and >= 0"),
    (lambda: MonitorConfig(settle_tolerances={"inner_fold": 3.0, "outer_fold": 3.0,
                                              "strip_rotation": 3.0, "deployed_size": 0.0}),
     "settle_tolerances['deployed_size'] = 0.0 must be finite and > 0"),
    (lambda: Scenario(rate_hz=math.inf), "rate_hz = inf must be finite and > 0"),
    (lambda: Scenario(release_jitter_s=-0.1), "release_jitter_s = -0.1 must be finite and >= 0"),
    (lambda: HairpinConfig("a0", "s", release_latency_s=-1.0), "release_latency_s = -1.0 must be finite and >= 0"),
    (lambda: HairpinFaults(late_s=math.inf), "late_s = inf must be finite and >= 0"),
    (lambda: CommandGate(future_tolerance_s=-1.0), "future_tolerance_s = -1.0 must be finite and >= 0"),
    (lambda: CommandGate(max_lifetime_s=math.nan), "max_lifetime_s = nan must be finite and >= 0"),
])
def test_the_cores_refuse_with_the_shared_wording(make, message):
    with pytest.raises(ValueError) as error:
        make()
    assert str(error.value) == message


def test_the_finite_number_rule_is_written_once():
    """Every scalar finiteness check in deploy_ros is is_finite_number: no file words the rule
    (a number, not a bool, finite) again with math.isfinite or its own isinstance test."""
    package = Path(__file__).resolve().parents[2] / "deploy_ros"
    rule = package / "model" / "validation.py"
    again = [f"{path.relative_to(package.parent)}:{number}" for path in sorted(package.rglob("*.py")) if path != rule
             for number, line in enumerate(path.read_text().splitlines(), 1)
             if "math.isfinite(" in line or re.search(r"isinstance\(\w+, \(int, float\)\)", line)]
    assert again == []
