"""The energy balance of a cut (efgcut.cutting.energy): each term against an exact answer, the
balance of an elastic cut (conservative, so the work of the tool is what it stores), and the terms
of a real multi-chip cut."""

import numpy as np
import pytest
import scipy.sparse as sp

from efgcut.assembly import assemble_stiffness
from efgcut.contact import SLIP, ContactLaw, contact_response
from efgcut.cutting.config import make_case
from efgcut.cutting.energy import (
    ENERGY_COLUMNS,
    chip_energy,
    contact_energy,
    degradation_release,
    elastic_energy,
    friction_dissipation,
)
from efgcut.cutting.model import build_model
from efgcut.cutting.results import FIELDS, summary
from efgcut.cutting.simulation import HISTORY_COLUMNS, simulate

# strengths nothing reaches: the cut stays elastic
UNBREAKABLE = dict(
    XT=1e5,
    XC=1e5,
    YT=1e5,
    YC=1e5,
    S12=1e5,
    strength_theta_deg=(0.0, 90.0),
    normal_strength=(1e5, 1e5),
    shear_strength=(1e5, 1e5),
)


def _column(result, name):
    return np.array([row[name] for row in result.history])


def test_contact_energy_is_that_of_the_penalty_springs():
    law = ContactLaw(alpha_n=100.0, alpha_t=50.0, mu=0.5)
    gap = np.array([-0.01, -0.02, 0.3])  # two in contact, one open
    normal = np.tile([0.0, 1.0], (3, 1))
    slip = np.array([[-0.001, 0.0], [0.0, 0.0], [1.0, 0.0]])
    resp = contact_response(gap, normal, np.zeros((3, 2, 2)), slip, np.zeros(3), law)
    # f_N = 1 and 2; the first sticks with f_T = -alpha_t t.d = -50 * 0.001
    expected = 0.5 * 100.0 * (0.01**2 + 0.02**2) + 0.5 * 0.05**2 / 50.0
    assert contact_energy(law, resp) == pytest.approx(expected, rel=1e-12)
    assert contact_energy(law, resp, np.array([False, True, True])) == pytest.approx(0.5 * 100.0 * 0.02**2)


def test_friction_dissipation_is_the_force_times_the_plastic_slip():
    law = ContactLaw(alpha_n=100.0, alpha_t=50.0, mu=0.5)
    gap, normal = np.array([-0.01]), np.array([[0.0, 1.0]])  # f_N = 1, tangent t = (-1, 0)
    old = np.array([[1.0, 2.0]])
    x = old + np.array([[0.05, 0.0]])  # the point moves +0.05 while the tool advances 0.15
    resp = contact_response(gap, normal, np.zeros((1, 2, 2)), x - old - [0.15, 0.0], np.zeros(1), law)
    assert resp.status[0] == SLIP and resp.tangential[0] == pytest.approx(-0.5)
    # t.d = 0.1 of which (0 - f_T) / alpha_t = 0.01 is the spring's: 0.09 plastic, under a force
    # growing from 0 to 0.5 (the trapezoid's mean 0.25)
    d = friction_dissipation(law, np.zeros(1), old, 1.0, x, 1.15, resp)
    assert d == pytest.approx(0.25 * 0.09, rel=1e-12)


@pytest.fixture(scope="module")
def elastic_model():
    return build_model(make_case(nodes=1200, fibre_angle_deg=45.0, friction=0.0, **UNBREAKABLE))


def test_chip_energy_of_every_point_is_the_stored_energy(elastic_model):
    m = elastic_model
    u = np.random.default_rng(3).normal(size=m.region.n_dof) * 1e-3
    everything = np.ones(m.region.n_points, bool)
    stored = elastic_energy(m.stiffness_intact, u) - elastic_energy(m.supports_stiffness, u)
    assert chip_energy(m, u, m.failure.initial_state(), everything) == pytest.approx(stored, rel=1e-10)
    assert chip_energy(m, u, m.failure.initial_state(), ~everything) == 0.0


def _cut(model, **settings):
    """The elastic case with other settings (the same cloud: its region is reused)."""
    return simulate(build_model(make_case(**{**model.case.model_dump(), **settings})))


def test_an_elastic_frictionless_cut_stores_the_work_of_the_tool(elastic_model):
    result = _cut(elastic_model, max_advance_mm=0.03, increment_mm=0.002)
    assert set(ENERGY_COLUMNS) <= set(HISTORY_COLUMNS)
    assert not result.chip_complete and _column(result, "failed_shear").max() == 0
    W, U, C = (_column(result, c) for c in ENERGY_COLUMNS[:1] + ENERGY_COLUMNS[1:2] + ENERGY_COLUMNS[3:4])
    # nothing fails, so the tool's work is the trapezoid of the converged forces
    a, fc = _column(result, "advance_mm"), _column(result, "Fc_N_per_mm")
    assert W[-1] == pytest.approx(np.trapezoid(np.r_[0.0, fc], np.r_[0.0, a]), rel=1e-12)
    # The discrete system is conservative and its energy quadratic in the advance while the contact
    # set holds (force linear in the advance), where the trapezoid rule is exact: the balance
    # closes to the Newton tolerance (measured 1e-12 of W)
    assert W[-1] > 0 and C[-1] > 0
    np.testing.assert_allclose(W, U + C, rtol=1e-9, atol=1e-12 * W[-1])
    assert np.all(_column(result, "D_friction_Nmm_per_mm") == 0.0)
    assert np.all(_column(result, "E_chips_Nmm_per_mm") == 0.0)


def test_with_friction_the_elastic_balance_still_closes(elastic_model):
    result = _cut(elastic_model, friction=0.3, max_advance_mm=0.06, increment_mm=0.002)
    h = result.history[-1]
    assert _column(result, "slip").max() > 0
    W, D_f = h["W_tool_Nmm_per_mm"], h["D_friction_Nmm_per_mm"]
    assert D_f > 0
    # Where points slip on, force and slip are linear in the advance and the trapezoid is exact;
    # the residue is where a point changes between stick and slip within an increment (measured
    # 3e-7 W at this increment, 6e-8 W at half of it)
    assert abs(h["D_failure_Nmm_per_mm"]) < 2e-6 * W
    assert W == pytest.approx(h["U_elastic_Nmm_per_mm"] + h["U_contact_Nmm_per_mm"] + D_f, rel=2e-6)


@pytest.fixture(scope="module")
def two_chips():
    return simulate(build_model(make_case(nodes=1200, fibre_angle_deg=45.0, chips=2)))


def test_a_multi_chip_cut_dissipates_by_failure_and_its_balance_closes(two_chips):
    result = two_chips
    assert len(result.chips) == 2
    terms = {c: _column(result, c) for c in ENERGY_COLUMNS}
    W = terms["W_tool_Nmm_per_mm"]
    for name in ENERGY_COLUMNS:  # (D_failure, a remainder, to round-off)
        assert np.all(terms[name] >= -1e-12 * W[-1]), name
    # cumulative terms never fall; the dissipation by failure, a remainder, does not either
    grow = ("W_tool_Nmm_per_mm", "D_friction_Nmm_per_mm", "E_chips_Nmm_per_mm", "E_released_Nmm_per_mm")
    for name in (*grow, "D_failure_Nmm_per_mm"):
        assert np.all(np.diff(terms[name]) >= -1e-9 * W[-1]), name
    closed = sum(terms[c] for c in ENERGY_COLUMNS if c not in ("W_tool_Nmm_per_mm", "U_supports_Nmm_per_mm"))
    np.testing.assert_allclose(closed, W, rtol=1e-12, atol=1e-14)
    first = int(np.argmax(_column(result, "chips") >= 1))
    assert terms["D_failure_Nmm_per_mm"][first] > 0  # the first chip dissipated energy
    assert terms["E_chips_Nmm_per_mm"][-1] > 0  # and took some along when it was removed
    assert terms["E_released_Nmm_per_mm"][-1] > 0  # and the workpiece sprang back


def test_the_energy_a_damage_change_releases_is_that_of_the_stiffness_change(two_chips):
    m = two_chips.model
    old, new = m.failure.initial_state(), two_chips.final.damage
    u = np.random.default_rng(5).normal(size=m.region.n_dof) * 1e-3
    K_old = assemble_stiffness(m.region, m.failure.point_stiffness(old))
    K_new = assemble_stiffness(m.region, m.failure.point_stiffness(new))
    expected = elastic_energy(K_old, u) - elastic_energy(K_new, u)
    assert expected > 0
    assert degradation_release(m, u, old, new) == pytest.approx(expected, rel=1e-10)
    assert degradation_release(m, u, new, new) == 0.0


def test_where_a_chip_completes_the_stored_energy_is_that_of_the_completing_damage(two_chips):
    # the cut ends at the row where its second chip completed: U there is 1/2 u^T K u with K
    # assembled anew from that damage (the solution's stiffness lacks the completing check)
    m, final = two_chips.final_model, two_chips.final
    K = assemble_stiffness(m.region, m.failure.point_stiffness(final.damage)) + m.supports_stiffness
    K = K + sp.diags(m.anchor_springs)  # the weak springs that hold the nodes the chips reached
    row = two_chips.history[-1]
    assert row["chips"] == 2
    assert row["U_elastic_Nmm_per_mm"] == pytest.approx(elastic_energy(K, final.u), rel=1e-9)


def test_the_summary_reports_the_balance_through_the_schema(two_chips):
    result, depth = two_chips, two_chips.model.case.depth_mm
    data = summary(result, 1.0)
    balance = data["energy_balance"]
    last = result.history[-1]
    assert balance["tool_work"] == last["W_tool_Nmm_per_mm"]
    assert FIELDS["failure_dissipation"].from_summary(data) == last["D_failure_Nmm_per_mm"]
    assert FIELDS["friction_dissipation"].from_summary(data) == last["D_friction_Nmm_per_mm"]
    assert data["specific_cutting_energy"] == pytest.approx(result.steady["mean_cutting_force"] / depth)
    surface = sum(c.area_mm2 for c in result.chips) / depth
    assert balance["new_surface_mm"] == pytest.approx(surface)
    # the last chip completed at the last row (the cut ends with it)
    assert data["dissipated_energy_per_surface"] == pytest.approx(last["D_failure_Nmm_per_mm"] / surface)
    shares = balance["per_chip"]
    assert [c["chip"] for c in shares] == [1, 2]
    assert sum(c["failure_dissipation"] for c in shares) == pytest.approx(last["D_failure_Nmm_per_mm"])
    assert sum(c["new_surface_mm"] for c in shares) == pytest.approx(surface)
    assert all(c["per_surface"] > 0 for c in shares)


@pytest.fixture(scope="module")
def unilateral_cut():
    """Coarse, two chips, the unilateral law: cracks close and open again under the tool."""
    return simulate(build_model(make_case(nodes=1200, fibre_angle_deg=45.0, chips=2, degradation_law="unilateral")))


def test_closure_release_is_the_share_of_the_points_whose_cracks_only_closed_or_opened(unilateral_cut):
    from dataclasses import replace

    from efgcut.cutting.energy import closure_release

    m, final = unilateral_cut.final_model, unilateral_cut.final
    damage = final.damage
    u = final.u
    damaged = np.flatnonzero((damage.modes != 0) & (m.region.weights > 0))
    assert damaged.size > 20
    rng = np.random.default_rng(7)
    flip = rng.choice(damaged, 10, replace=False)
    fail = np.flatnonzero((damage.modes == 0) & (m.region.weights > 0))[:5]
    # new: ten damaged points' closure bits flipped (their cracks closed or opened), five intact
    # points failed as the first damaged one did, one of them taking closure bits with its failure
    bits = damage.closure.bits.copy()
    bits[flip] ^= 0b111  # every crack family's bit: the one of the point's failure among them
    bits[fail[0]] = 0b111
    modes = damage.modes.copy()
    modes[fail] |= modes[damaged[0]]
    new = replace(damage, modes=modes, closure=replace(damage.closure, bits=bits))
    only = np.zeros(m.region.n_points, bool)
    only[flip] = True
    expected = chip_energy(m, u, damage, only) - chip_energy(m, u, new, only)
    assert expected != 0.0
    assert closure_release(m, u, damage, new) == pytest.approx(expected, rel=1e-12)
    # the rest of the change, the failure's, is that of the failed points
    failed = np.zeros(m.region.n_points, bool)
    failed[fail] = True
    rest = chip_energy(m, u, damage, failed) - chip_energy(m, u, new, failed)
    total = degradation_release(m, u, damage, new)
    assert total == pytest.approx(expected + rest, rel=1e-10)
    assert closure_release(m, u, damage, damage) == 0.0


def test_under_the_unilateral_law_closure_is_booked_apart_and_failure_only_dissipates(unilateral_cut):
    result = unilateral_cut
    terms = {c: _column(result, c) for c in ENERGY_COLUMNS}
    W = terms["W_tool_Nmm_per_mm"]
    # closing cracks regain stiffness at a fixed displacement: energy the law adds (here more than
    # the tool's work), booked to E_closure ...
    assert terms["E_closure_Nmm_per_mm"][-1] < -W[-1]
    # ... so that what remains, the failure's, never falls (it fell by 0.064 N mm/mm in one
    # increment, to -0.094 at the end, while the two were one term)
    assert np.all(np.diff(terms["D_failure_Nmm_per_mm"]) >= -1e-9 * W[-1])
    assert terms["D_failure_Nmm_per_mm"][-1] > 0


def test_the_symmetric_law_books_nothing_to_closure(two_chips):
    assert np.all(_column(two_chips, "E_closure_Nmm_per_mm") == 0.0)
