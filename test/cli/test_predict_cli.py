"""`deploy-ros predict` keeps its contract: JSON keys, frame, units, and exit 2 on bad input."""
import json
import subprocess
import sys

import numpy as np
import pytest

from deploy_ros.cli.main import main

BASE = ["predict", "--L1", "1.7", "--b", "0.2", "--d1", "0.1", "--d2", "0.5", "--json"]


def run(capsys, *extra):
    code = main(BASE + list(extra))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_full_phase_by_angle(capsys):
    code, out, _ = run(capsys, "--phase", "full", "--angle", "160")
    data = json.loads(out)
    assert code == 0
    assert set(data) == {"points", "folds_deg", "phi_deg", "d_over_df"}
    assert set(data["points"]) == {"A", "B", "C", "D", "E", "F"}
    assert data["folds_deg"] == {"B'E'": 180.0, "BE": pytest.approx(160.0)}
    c = np.array(data["points"]["C"])
    assert c[0] == pytest.approx(c[1])  # C on the diagonal plane y = x
    assert data["d_over_df"] == pytest.approx(2 * np.sqrt(2) * c[0] / (np.sqrt(2) * 1.7))
    assert 0 < data["phi_deg"] < 90


def test_partial_phase_by_size_has_the_inner_fold_points(capsys):
    code, out, _ = run(capsys, "--phase", "partial", "--size", "0.8")
    data = json.loads(out)
    assert code == 0 and "phi_deg" not in data
    assert set(data["points"]) == {"A", "B", "C", "D", "E", "F", "B'", "E'"}
    assert data["points"]["A"][1:] == [0.0, 0.0]  # A on the mid-plane, z = 0
    assert data["points"]["F"][2] == pytest.approx(0.2)  # shorter longeron at z = b while folded
    assert data["d_over_df"] == pytest.approx(0.8)


@pytest.mark.parametrize("extra, param", [
    (["--phase", "full", "--size", "1.2"], "--size"),
    (["--phase", "partial", "--angle", "190"], "--angle"),
    (["--phase", "full", "--angle", "nan"], "--angle"),
])
def test_out_of_range_parameter_exits_2_naming_it(capsys, extra, param):
    code, out, err = run(capsys, *extra)
    assert code == 2 and out == ""
    assert param in err and "must be in" in err


@pytest.mark.parametrize("geometry, param", [
    (["--d1", "0.5", "--d2", "0.5"], "--d1"),
    (["--d2", "0.85"], "--d2"),  # at L1/2: the fold would leave the strip
    (["--b", "0.9"], "--b"),
    (["--L1", "inf"], "--L1"),
])
def test_bad_geometry_exits_2_naming_the_parameter(geometry, param):
    args = dict(zip(BASE[1:9:2], BASE[2:9:2]))
    args.update(dict(zip(geometry[::2], geometry[1::2])))
    argv = [sys.executable, "-m", "deploy_ros.cli.main", "predict", "--phase", "full", "--angle", "150", "--json"]
    for key, value in args.items():
        argv += [key, value]
    proc = subprocess.run(argv, capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ""
    assert param in proc.stderr
