"""`deploy-ros sensitivity`: every input has a documented range, the figures move as the geometry
says they must, and the latch-time spread can set the monitor's envelope."""
import contextlib
import io
import json
from dataclasses import fields

import numpy as np
import pytest

from deploy_ros.benchmark import sensitivity as sv
from deploy_ros.cli.main import main
from deploy_ros.dynamics.properties import PROPERTY_GUESSES, PROPERTY_RANGES, PROTOTYPE
from deploy_ros.prediction.envelope import EnvelopeModel, EnvelopeSettings

QUICK = ["--samples", "3", "--level", "one-dof", "--inputs", "strip_width_m,square_gap_m,flange_width_m"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """One quick run: (JSON printed, output directory)."""
    out = tmp_path_factory.mktemp("sensitivity")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["sensitivity", *QUICK, "--json", "--out", str(out)]) == 0
    return json.loads(printed.getvalue()), out


def test_every_property_has_a_range_around_its_nominal_and_a_source():
    ranges = sv.input_ranges()
    assert {f.name for f in fields(PROTOTYPE)} == set(PROPERTY_GUESSES)
    for name, spec in ranges.items():
        assert spec.low <= spec.nominal <= spec.high and spec.source, name
    assert all(PROPERTY_RANGES[name] == PROPERTY_GUESSES[name][:2] for name in PROPERTY_RANGES)


def test_the_figures_move_as_the_geometry_says(study):
    document, out = study
    nominal, tornado = document["nominal"], {row["input"]: row for row in document["tornado"]}
    # With the squares touching, square 1's flange reaches into square 2's folded wall by the whole
    # flange width w (square to square, kinematics.clearance); a gap of w or more clears it.
    assert nominal["square1_flange_stall_m"] == pytest.approx(0.01, rel=1e-9)
    assert tornado["flange_width_m"]["at_high"]["square1_flange_stall_m"] == pytest.approx(0.012)
    assert tornado["square_gap_m"]["at_high"]["square1_flange_stall_m"] == 0.0
    # A narrower strip stands taller relative to its width with the folds at the centre.
    widths = tornado["strip_width_m"]
    assert widths["at_low"]["h_over_b_centre_fold"] > nominal["h_over_b_centre_fold"] > widths["at_high"]["h_over_b_centre_fold"]
    assert nominal["planner_choice"] == "1|2,3" and sum(document["planner_choice"].values()) == pytest.approx(1.0)
    spread = document["monte_carlo"]["latch_s_release_1"]
    assert spread["min"] <= spread["p05"] <= spread["median"] <= spread["p95"] <= spread["max"]
    assert len(document["draws"]) == 3
    for name in ("sensitivity.json", "tornado.png", "spread.png"):
        assert (out / name).stat().st_size > 0
    assert (out / "tornado.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_latch_spread_sets_each_release_envelope_when_asked(study):
    document, _ = study
    settings = sv.envelope_settings(document)
    assert EnvelopeSettings().latch_factors == ()  # the declared x0.5..x2 stays the default
    timing = type("Timing", (), {"progress": lambda self, j, t: np.clip(np.asarray(t) / 0.5, 0, 1),
                                 "duration_s": lambda self, j: 0.5})()
    model = EnvelopeModel(timing, 2, settings)
    for j, row in enumerate(document["envelope_factors"]):
        assert settings.factors(j) == (row["fastest"], row["slowest"])
        envelope = model.envelope(j, np.zeros(4))
        assert envelope.earliest_latch_s < envelope.predicted_latch_s < envelope.latest_latch_s
    with pytest.raises(ValueError, match="latch_factors of release 1"):
        EnvelopeSettings(latch_factors=((2.0, 1.0),))


@pytest.mark.parametrize("argv, option", [(["--inputs", "nothing"], "--inputs"), (["--level", "best"], "--level"),
                                          (["--samples", "0"], "--samples")])
def test_bad_options_are_refused_naming_the_option(argv, option, capsys):
    assert main(["sensitivity", *argv]) == 2
    assert option in capsys.readouterr().err
