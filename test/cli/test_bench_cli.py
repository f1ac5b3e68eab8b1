"""`deploy-ros bench`: stable JSON keys, accuracy and failure counts, files written. Speed is
printed as ratios, never asserted."""
import contextlib
import io
import json

import pytest

from deploy_ros.cli.main import main
from deploy_ros.kinematics import methods as km

QUICK = ["--samples", "8", "--map-samples", "5", "--repeats", "1", "--timing-budget", "0.002"]


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """One quick run: (JSON printed, output directory)."""
    directory = tmp_path_factory.mktemp("bench")
    scenes = directory / "scenes.yaml"
    scenes.write_text("scenes:\n  sequencing:\n    position_tolerance_m: 1.0e-6\n    timing_tolerance_s: null\n"
                      "    rate_hz: 20\n    environment: flight\n    level: reference\n    consumers: []\n")
    out = directory / "out"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["bench", *QUICK, "--scenes", str(scenes), "--out", str(out), "--json"]) == 0
    return json.loads(printed.getvalue()), out


def test_json_has_the_stable_keys_and_the_default_is_exact(bench):
    document, out = bench
    assert {"methods", "baseline"} <= document.keys()
    for row in [*document["methods"], document["baseline"]]:
        assert {"name", "ns_per_config", "max_error_m", "failures"} <= row.keys()
        assert row["ns_per_config"] > 0
    rows = {row["name"]: row for row in document["methods"]}
    assert set(km.METHODS) | {"explicit-rk45-events", "implicit-radau-events"} <= rows.keys()
    default = rows[km.DEFAULT_METHOD]
    assert default["failures"] == 0 and default["max_error_m"] <= 1e-12
    assert rows["table-phi-2049"]["max_error_m"] < rows["table-phi-33"]["max_error_m"] < km.FAILURE_ERROR_M
    baseline = document["baseline"]
    assert baseline["name"] == "paper-fsolve" and baseline["failures"] >= 3  # phi = 0 on each square
    assert rows["newton-rigid"]["failures"] > 0  # the prototype's folds sit at the L2 tips: ED has no length
    assert rows["explicit-rk45-events"]["failures"] == 0 and rows["explicit-rk4-fixed-10ms"]["failures"] >= 1
    assert all(row["outside_zone"] == 0 for row in document["stability"]["kinematics"])
    # Squares 2 and 3 lead and lag by centimetres when each has its own degree of freedom, so a
    # micrometre on the path takes the reference.
    fidelity = document["fidelity"]
    assert fidelity["scenes"][0]["selected"] == "reference" and fidelity["scenes"][0]["agrees"]
    [flight] = fidelity["environments"]
    assert flight["environment"] == "flight" and flight["reference_strip_continuity_m"] <= 1e-3
    for level in flight["levels"]:
        assert level["cpu_s"] >= 0 and {"latch_error_s", "position_error_on_path_m"} <= level.keys()
        assert [len(release["latch_s"]) for release in level["releases"]] == [1, 2]
    sweep = document["retractor"]["sweep"]
    assert sweep[0]["tension_star_n"] == 0.0 and sweep[0]["valid"] and not sweep[-1]["valid"]
    assert json.loads((out / "bench.json").read_text()) == document


def test_table_and_charts_are_written(bench):
    _, out = bench
    table = (out / "bench.txt").read_text()
    assert "x fsolve" in table and km.DEFAULT_METHOD in table and "fidelity per scene" in table
    for name in ("speed_accuracy.png", "stability_map.png", "release_dynamics.png", "fidelity.png", "retractor.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


@pytest.mark.parametrize("argv, param", [(["--samples", "0"], "--samples"), (["--timing-budget", "nan"], "--timing-budget"),
                                         (["--scenes", "/nonexistent.yaml"], "--scenes")])
def test_bad_options_are_refused_naming_the_option(argv, param, capsys):
    assert main(["bench", *argv]) == 2
    assert param in capsys.readouterr().err
