"""The stability map pinned: the default never fails, every other method fails only inside its
declared zone and does fail where the zone says, fixed steps fail at latching when too long."""
import numpy as np
import pytest

from deploy_ros.benchmark import stability as st
from deploy_ros.kinematics import methods as km
from deploy_ros.kinematics.structure_file import load_structure

MODULE, SCHEME = load_structure()
OUTER = MODULE.squares[-1]


@pytest.fixture(scope="module")
def kinematic_map():
    return st.kinematic_stability_map(OUTER.L1, OUTER.b, samples=13)


def failures(kinematic_map, name, fraction=None, phi=None):
    """Failure mask of one method, optionally at one fold location and/or rotation."""
    mask = kinematic_map.failed[kinematic_map.methods.index(name)]
    if fraction is not None:
        mask = mask[list(kinematic_map.fractions).index(fraction)]
    if phi is not None:
        mask = mask[..., np.argmin(abs(kinematic_map.phi - phi))]
    return mask


def test_no_method_fails_outside_its_declared_zone(kinematic_map):
    for row in kinematic_map.summary():
        assert row["outside_zone"] == 0, row


def test_the_default_and_the_tables_in_phi_never_fail_and_the_default_is_exact(kinematic_map):
    for name in (km.DEFAULT_METHOD, "closed-form-trig", "closed-form-size", *(f"table-phi-{n}" for n in km.TABLE_ENTRIES)):
        assert not failures(kinematic_map, name).any(), name
    default = kinematic_map.methods.index(km.DEFAULT_METHOD)
    assert kinematic_map.error[default].max() <= 1e-12


def test_each_failing_method_fails_where_the_map_says(kinematic_map):
    # The paper's route divides by tan(phi): 0/0 at the latch, whatever the fold location.
    assert failures(kinematic_map, "paper-fsolve", phi=0.0).all()
    # Newton on the rigid set: the double root at the latch, a degenerate ED, the centre fold.
    assert failures(kinematic_map, "newton-rigid", phi=0.0).all()
    assert failures(kinematic_map, "newton-rigid", fraction=1.0, phi=0.8)
    assert failures(kinematic_map, "newton-rigid", fraction=0.0, phi=0.8)
    assert not failures(kinematic_map, "newton-rigid", fraction=0.6, phi=0.8)
    # The paper's |CD| equation is a tangency: Newton on it fails mid-phase too.
    assert failures(kinematic_map, "newton-paper", fraction=0.6, phi=0.8)
    # Solved for d/d_f near the latch, where the size stops changing with the fold angle.
    near_latch = kinematic_map.phi < 1e-2
    assert failures(kinematic_map, "newton-size")[:, near_latch].any()
    assert failures(kinematic_map, "table-size-257")[:, (kinematic_map.phi > 1e-4) & near_latch].all()
    # Per-point scipy solves from the flat guess where ED has no length (the prototype's folds).
    for name in ("scipy-root", "scipy-least-squares"):
        assert failures(kinematic_map, name, fraction=1.0).any(), name


def test_fixed_steps_fail_at_latching_only_when_longer_than_the_tolerance():
    sweeps = st.dynamics_stability_map(MODULE, SCHEME, steps_s=(1e-4, 1e-3, 1e-2, 3e-2), tolerances=(1e-2, 1e-4, 1e-8))
    for sweep in sweeps:
        assert not (sweep.failed & ~sweep.zone).any(), sweep.label
    fixed, rk45, radau = sweeps
    assert list(fixed.failed) == [False, False, True, True]
    assert not rk45.failed[1:].any() and not radau.failed.any()
    assert np.all(np.diff(fixed.latch_error_s) > 0)  # the latch is noticed later as the step grows
