"""The paper's Sec. V story on the model: the tight prototype's inner square jams against the
folded middle square in release 1, and moving set 2's hairpins out, beyond the L2 tip, clears it
at the cost of a bent diagonal batten (paper Secs. IV.B and V)."""
import numpy as np
import pytest

from deploy_ros.dynamics import integrate as di
from deploy_ros.dynamics.batten import batten_bending
from deploy_ros.dynamics.coupled import build_coupled_model, integrate_coupled
from deploy_ros.dynamics.loads import full_fold_rotation
from deploy_ros.dynamics.model import build_step_model
from deploy_ros.dynamics.properties import PROTOTYPE
from deploy_ros.kinematics.clearance import contact_progress, sequence_clearance
from deploy_ros.kinematics.module import module_state
from deploy_ros.kinematics.section import STAR_ROTATION_RAD
from deploy_ros.kinematics.structure_file import load_structure, structure_section
from deploy_ros.planning.limits import PlanningLimits
from deploy_ros.planning.placement import search_placement, with_set_fold
from dataclasses import replace

TIGHT, SCHEME = load_structure("config/prototype_1p7m_tight.yaml")
DEFAULT, _ = load_structure("config/prototype_1p7m.yaml")
LIMITS = PlanningLimits.from_parameters(structure_section("config/prototype_1p7m_tight.yaml")["planning"])
UNDAMPED = replace(PROTOTYPE, hinge_damping_nms_per_rad=0.0)


def relocated():
    """The tight prototype with the search's relocation of set 2 (on square 2)."""
    search = search_placement(TIGHT, [[1], [2, 3]], LIMITS, points=61)
    return with_set_fold(TIGHT, [search.moved_square], search.relocation()["fraction"]), search


def test_the_original_placement_jams_and_leaves_the_inner_square_partly_deployed():
    """Contact, not a latch: the release stops where square 1's L1 longeron meets square 2's
    folded wall, the strip still turned some 15 deg from flat."""
    history = di.integrate_with_events(build_step_model(TIGHT, SCHEME, 0, PROTOTYPE))
    assert history.jammed and not history.latched and history.time_to_latch_s == np.inf
    stall = contact_progress(TIGHT, SCHEME, 0)
    assert history.progress(di.HORIZON_S) == pytest.approx(stall) and 0.8 < stall < 0.95
    state = module_state(TIGHT, SCHEME, 0, stall)
    assert 5 < np.degrees(state.phi[0]) < 20  # square 1 not flat ...
    assert state.size[0] < 1.0 and np.degrees(state.outer_fold[0]) < 179  # ... its fold not straight
    # The reference, the square at its own progress, stops at the same contact.
    coupled = integrate_coupled(build_coupled_model(TIGHT, SCHEME, 0, PROTOTYPE))
    assert coupled.jammed == (True,) and not coupled.latched
    assert coupled.progress(di.HORIZON_S)[0] == pytest.approx(stall, abs=1e-6)
    # The structure that the default file describes, 45 mm apart, clears the same release.
    assert di.integrate_with_events(build_step_model(DEFAULT, SCHEME, 0, PROTOTYPE)).latched


def test_the_relocated_placement_clears_and_deploys_fully():
    module, search = relocated()
    assert search.relocation()["fraction"] > search.configured_fraction
    assert sequence_clearance(module, SCHEME, samples_per_step=65).least >= -1e-9
    assert all(contact_progress(module, SCHEME, j) is None for j in range(len(SCHEME)))
    histories = [di.integrate_with_events(build_step_model(module, SCHEME, j, PROTOTYPE)) for j in range(2)]
    assert all(h.latched for h in histories)


def test_the_bent_batten_drives_release_2_and_the_energy_balances():
    """Without damping, the folds' and the batten's stored energy is the kinetic energy at the latch."""
    module, _ = relocated()
    model = build_step_model(module, SCHEME, 1, UNDAMPED)
    batten = batten_bending(module.squares[1].geometry, module.section, UNDAMPED)
    assert model.drive.full_batten == pytest.approx(batten.stiffness_nm_per_rad) and batten.share > 0
    history = di.REFERENCE_DYNAMICS.integrate(model)
    assert history.latched
    energy = [model.energy(p, v) for p, v in zip(history.p, history.p_dot)]
    assert np.ptp(energy) < 1e-8 * energy[0]
    folds = model.potentials(0.0)["folds"]
    bent = batten.energy(full_fold_rotation(0.0)[0])
    assert full_fold_rotation(0.0)[0] == pytest.approx(STAR_ROTATION_RAD)
    assert 0.5 * model.mass(1.0) * history.p_dot[-1] ** 2 == pytest.approx(folds + bent, rel=1e-8)
    unbent = di.integrate_with_events(build_step_model(TIGHT, SCHEME, 1, PROTOTYPE))
    moved = di.integrate_with_events(build_step_model(module, SCHEME, 1, PROTOTYPE))
    assert moved.time_to_latch_s < unbent.time_to_latch_s  # more stored energy, same masses


def test_the_relocation_bends_the_batten_past_what_the_longerons_take():
    """What the paper warned of: the moment the bent batten puts on the longerons could buckle
    the strips. With the nominal properties it is above their peak fold moment, so the planner
    refuses the relocation at its safety factor, and the tight prototype cannot be planned."""
    module, search = relocated()
    ratio = batten_bending(module.squares[1].geometry, module.section, PROTOTYPE).moment_ratio(STAR_ROTATION_RAD)
    assert ratio > 1.0 > search.allowed_ratio
    assert not search.relocation()["acceptable"]
