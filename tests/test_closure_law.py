"""The continuous closure law (closure_law = "continuous"): a crack that closes keeps the stress it
had at the strain where it closes, and its regained stiffness acts on the strain from there on;
one that opens returns to the open law; energy is conserved at a closure and released at an
opening."""

from dataclasses import replace

import numpy as np
import pytest

from efgcut.assembly import assemble_stiffness, strains
from efgcut.cutting import simulation as sim
from efgcut.cutting.config import make_case
from efgcut.cutting.energy import ENERGY_COLUMNS, chip_energy, closure_release, offset_energy
from efgcut.cutting.equilibrium import prestress_force
from efgcut.cutting.failure.closure import ClosureState
from efgcut.cutting.model import build_model
from efgcut.errors import SettingError
from efgcut.material import MATRIX_CLOSED, N_CLOSURE, PLANE_CLOSED, SEPARATION, SHEAR, TRANSVERSE, strain_rotation

THETA = 45.0


@pytest.fixture(scope="module")
def model():
    case = make_case(nodes=1200, fibre_angle_deg=THETA, degradation_law="unilateral", closure_law="continuous")
    return build_model(case)


def _uniform(model, eps_xy):
    """Nodal parameters of the uniform strain eps_xy: the linear MLS basis reproduces it exactly."""
    x, y = model.region.nodes[:, 0], model.region.nodes[:, 1]
    u = np.empty(model.region.n_dof)
    u[0::2] = eps_xy[0] * x + 0.5 * eps_xy[2] * y
    u[1::2] = eps_xy[1] * y + 0.5 * eps_xy[2] * x
    return u


def _xy(eps_material):
    return np.linalg.solve(strain_rotation(THETA), np.asarray(eps_material, float))


def _damaged(model, modes_of_points):
    f = model.failure
    state = f.initial_state()
    modes = np.zeros_like(state.modes)
    for p, m in modes_of_points.items():
        modes[p] = m
    return replace(state, modes=modes)


def _sheared_then_shut(model):
    """A point failed in shear, its matrix crack opened and sheared, then pressed shut while
    still sheared: (point, open state, closed state, the strain it closed at)."""
    f = model.failure
    p = int(np.flatnonzero(model.zone.chip_zone)[0])
    state = f.evaluate(_uniform(model, _xy([0.0, 1e-3, 3e-3])), 0.0, _damaged(model, {p: SHEAR}))
    eps_star = _xy([0.0, -1e-3, 4e-3])
    return p, state, f.evaluate(_uniform(model, eps_star), 0.0, state), eps_star


def _psi(model, state, u, p):
    """The energy density at point p: 1/2 eps.D.eps + sigma_0.eps + psi_0."""
    eps = strains(model.region, u)[p]
    D = model.failure.point_stiffness(state, np.array([p]))[0]
    return 0.5 * eps @ D @ eps + state.closure.offset_energy(eps[None], np.array([p]))[0]


def _sigma(model, state, u, p):
    eps = strains(model.region, u)[p]
    D = model.failure.point_stiffness(state, np.array([p]))[0]
    return D @ eps + state.closure.stress[p]


def test_closing_keeps_the_stress_and_the_energy_and_stiffens_only_what_follows(model):
    f = model.failure
    p = int(np.flatnonzero(model.zone.chip_zone)[0])
    state = _damaged(model, {p: SHEAR})  # a matrix crack along the fibres, open
    u_open = _uniform(model, _xy([2e-4, 1e-3, 3e-3]))  # opened and sheared: friction-free sliding
    state = f.evaluate(u_open, 0.0, state)
    assert state.closure.bits[p] == 0 and not state.closure.stress.any()
    u_shut = _uniform(model, _xy([2e-4, -1e-3, 4e-3]))  # pressed shut while still sheared
    shut = f.evaluate(u_shut, 0.0, state)
    assert shut.closure.bits[p] == MATRIX_CLOSED
    # at the strain of the switch: the stress and the energy of the open crack
    np.testing.assert_allclose(_sigma(model, shut, u_shut, p), _sigma(model, state, u_shut, p), atol=1e-9)
    assert _psi(model, shut, u_shut, p) == pytest.approx(_psi(model, state, u_shut, p), rel=1e-12)
    # beyond it: the closed crack's stiffness, intact across the crack, the share s in shear
    d_eps = _xy([0.0, -2e-4, 1e-3])
    u_more = _uniform(model, _xy([2e-4, -1e-3, 4e-3]) + d_eps)
    D_closed = f.stiffness_table[SHEAR * N_CLOSURE + MATRIX_CLOSED]
    np.testing.assert_allclose(
        _sigma(model, shut, u_more, p) - _sigma(model, shut, u_shut, p), D_closed @ d_eps, rtol=1e-10
    )
    # and the secant law's stress is not continuous at the same switch (what the law replaces)
    assert np.abs(D_closed @ strains(model.region, u_shut)[p] - _sigma(model, state, u_shut, p)).max() > 10.0
    # the energy the closure changes release at a fixed displacement is nil
    assert closure_release(model, u_shut, state, shut) == pytest.approx(0.0, abs=1e-15)
    # ... and the internal force is unchanged: a closure needs no re-equilibration
    K_old = assemble_stiffness(model.region, f.point_stiffness(state))
    K_new = assemble_stiffness(model.region, f.point_stiffness(shut))
    f_new = K_new @ u_shut + prestress_force(model, shut)
    np.testing.assert_allclose(f_new, K_old @ u_shut, atol=1e-9 * np.abs(K_old @ u_shut).max())


def test_opening_returns_to_the_open_law_and_releases_what_the_closed_crack_stored(model):
    f = model.failure
    p, state, shut, eps_star = _sheared_then_shut(model)
    eps_open = _xy([0.0, 2e-3, 6e-3])
    u_open = _uniform(model, eps_open)
    opened = f.evaluate(u_open, 1e-3, shut)  # the next advance: the flip limit starts again
    assert opened.closure.bits[p] == 0 and not opened.closure.stress[p].any()
    D_open = f.stiffness_table[SHEAR * N_CLOSURE]
    D_closed = f.stiffness_table[SHEAR * N_CLOSURE + MATRIX_CLOSED]
    np.testing.assert_allclose(_sigma(model, opened, u_open, p), D_open @ eps_open, rtol=1e-9)
    # released: 1/2 (eps - eps*).(D_closed - D_open).(eps - eps*) over the point's weight, >= 0
    d = eps_open - eps_star
    expected = 0.5 * d @ (D_closed - D_open) @ d * model.region.weights[p]
    assert expected > 0
    assert closure_release(model, u_open, shut, opened) == pytest.approx(expected, rel=1e-10)


def test_a_closed_crack_opens_where_its_faces_met_not_at_zero_strain(model):
    """Closed at eps_22* = -1e-3, the crack carries compression beyond it; back at eps_22 = -5e-4,
    a strain still compressive (the secant law's test would keep it closed), it has passed the
    strain it closed at, the stress across it is tensile, and it opens."""
    f = model.failure
    p = int(np.flatnonzero(model.zone.chip_zone)[0])
    state = f.evaluate(_uniform(model, _xy([0.0, 1e-3, 0.0])), 0.0, _damaged(model, {p: TRANSVERSE}))
    shut = f.evaluate(_uniform(model, _xy([0.0, -1e-3, 0.0])), 0.0, state)
    assert shut.closure.bits[p] & MATRIX_CLOSED
    u_more = _uniform(model, _xy([0.0, -1.5e-3, 0.0]))
    more = f.evaluate(u_more, 1e-3, shut)
    assert more.closure.bits[p] & MATRIX_CLOSED
    assert model.material.to_material_axes(_sigma(model, more, u_more, p))[1] < 0
    u_back = _uniform(model, _xy([0.0, -5e-4, 0.0]))
    assert model.material.to_material_axes(_sigma(model, more, u_back, p))[1] > 0
    back = f.evaluate(u_back, 2e-3, more)
    assert not back.closure.bits[p] & MATRIX_CLOSED


def test_a_partial_opening_recloses_what_stays_closed_at_the_strain_reached(model):
    f = model.failure
    p = int(np.flatnonzero(model.zone.chip_zone)[0])
    modes = SHEAR | SEPARATION  # a matrix crack and the separated cutting plane
    both = replace(
        f.initial_state(),
        modes=np.where(np.arange(model.region.n_points) == p, modes, 0),
        closure=ClosureState.initial(model.region.n_points, True),
    )
    # both cracks open first, then both closed at eps_a: offsets
    eps_a = np.array([1e-3, -1e-3, 2e-3])
    at_p = np.arange(model.region.n_points) == p
    closed = replace(both.closure, bits=np.where(at_p, MATRIX_CLOSED | PLANE_CLOSED, 0))
    table = f.stiffness_table

    def stiffness_of(bits, points):
        return table[modes * N_CLOSURE + bits]

    was = both.modes != 0
    eps = np.zeros((model.region.n_points, 3))
    eps[p] = eps_a
    none = np.zeros(model.region.n_points, bool)
    shut = f.closure.carried(both.closure, closed, eps, was, none, stiffness_of)
    # the plane opens at eps_b, the matrix crack stays closed
    eps_b = np.array([2e-3, 5e-4, 5e-3])
    eps[p] = eps_b
    partial = replace(shut, bits=np.where(at_p, MATRIX_CLOSED, 0))
    after = f.closure.carried(shut, partial, eps, was, none, stiffness_of)
    # the stress is the open law's at eps_b, the stiffness beyond it the matrix-closed one
    sigma = table[modes * N_CLOSURE + MATRIX_CLOSED] @ eps_b + after.stress[p]
    np.testing.assert_allclose(sigma, table[modes * N_CLOSURE] @ eps_b, rtol=1e-12)

    # released: what the closed state stored beyond the open law, not negative
    def psi(c, bits):
        return 0.5 * eps_b @ table[modes * N_CLOSURE + bits] @ eps_b + c.offset_energy(eps_b[None], np.array([p]))[0]

    released = psi(shut, MATRIX_CLOSED | PLANE_CLOSED) - psi(after, MATRIX_CLOSED)
    d = eps_b - eps_a
    D0, D2 = table[modes * N_CLOSURE], table[modes * N_CLOSURE + (MATRIX_CLOSED | PLANE_CLOSED)]
    assert released == pytest.approx(0.5 * d @ (D2 - D0) @ d, rel=1e-10)
    assert released > 0


def test_the_secant_law_carries_no_offsets():
    m = build_model(make_case(nodes=1200, fibre_angle_deg=THETA, degradation_law="unilateral"))
    state = m.failure.initial_state()
    assert state.closure.stress is None
    assert prestress_force(m, state) is None
    assert offset_energy(m, np.zeros(m.region.n_dof), state) == 0.0


def test_closure_law_needs_unilateral_degradation():
    with pytest.raises(SettingError, match="closure_law"):
        make_case(closure_law="continuous")
    assert make_case().closure_law == "secant"


@pytest.fixture(scope="module")
def continuous_cut():
    case = make_case(nodes=1200, fibre_angle_deg=THETA, chips=2, degradation_law="unilateral", closure_law="continuous")
    return sim.simulate(build_model(case))


def test_under_the_continuous_law_closure_creates_no_energy_and_failure_only_dissipates(continuous_cut):
    r = continuous_cut
    assert len(r.chips) == 2
    terms = {c: np.array([row[c] for row in r.history]) for c in ENERGY_COLUMNS}
    W = terms["W_tool_Nmm_per_mm"][-1]
    # a closure releases nothing, an opening (or a second closure) a little, never less than
    # nothing: E_closure never falls (measured: +0.008 against W = 0.62 N mm/mm; the secant law
    # books -1.73 against W = 0.18, tests/test_energy.py)
    assert np.all(np.diff(terms["E_closure_Nmm_per_mm"]) >= -1e-12 * W)
    assert 0.0 < terms["E_closure_Nmm_per_mm"][-1] < 0.1 * W
    assert np.all(np.diff(terms["D_failure_Nmm_per_mm"]) >= -1e-9 * W)
    assert terms["D_failure_Nmm_per_mm"][-1] > 0
    # the offsets are part of the stored energy: the chips' share of it included
    final = r.final
    assert final.damage.closure.offset_stress() is not None
    m = r.final_model
    everything = m.region.weights > 0
    assert chip_energy(m, final.u, final.damage, everything) == pytest.approx(
        0.5 * final.u @ assemble_stiffness(m.region, m.failure.point_stiffness(final.damage)) @ final.u
        + offset_energy(m, final.u, final.damage),
        rel=1e-9,
    )


def test_checks_that_only_close_cracks_are_not_re_solved_and_change_nothing(continuous_cut, monkeypatch):
    import efgcut.cutting.equilibrium as equilibrium

    monkeypatch.setattr(equilibrium, "closings_only", lambda failure, old, new: False)
    case = make_case(nodes=1200, fibre_angle_deg=THETA, chips=2, degradation_law="unilateral", closure_law="continuous")
    solved = sim.simulate(build_model(case))
    a, b = continuous_cut.history, solved.history
    assert len(a) == len(b)
    for key in ("Fc_N_per_mm", "Ft_N_per_mm", "D_failure_Nmm_per_mm"):
        np.testing.assert_allclose([r[key] for r in a], [r[key] for r in b], rtol=1e-6, atol=1e-6)
    # the re-solves it skips cost iterations
    assert sum(r["newton_iterations"] for r in a) < sum(r["newton_iterations"] for r in b)


def test_the_progressive_model_takes_the_continuous_law_too():
    case = make_case(
        nodes=1200,
        fibre_angle_deg=90.0,
        failure_model="progressive",
        degradation_law="unilateral",
        closure_law="continuous",
    )
    r = sim.simulate(build_model(case))
    assert r.chip_complete
    closure = np.array([row["E_closure_Nmm_per_mm"] for row in r.history])
    W = r.history[-1]["W_tool_Nmm_per_mm"]
    assert np.all(np.diff(closure) >= -1e-12 * W)
    assert r.final.damage.closure.offset_stress() is not None  # closures happened, with offsets


def test_every_solve_starts_from_the_offsets_of_its_state(monkeypatch):
    """Each increment (and each re-equilibration after a chip's removal) starts from an equilibrium
    whose prestress is that of the damage it starts from: at theta 15 the removal leaves closed
    cracks with offsets in the workpiece."""
    import efgcut.cutting.chips as chips
    import efgcut.cutting.equilibrium as equilibrium

    solve = equilibrium.solve_increment
    checked = []

    def checking(model, base, eq, K, target, counters, rate=None):
        expected = prestress_force(model, base.damage)
        if expected is None:
            assert eq.prestress is None
        else:
            np.testing.assert_allclose(eq.prestress, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())
            checked.append(target)
        return solve(model, base, eq, K, target, counters, rate)

    monkeypatch.setattr(sim, "solve_increment", checking)
    monkeypatch.setattr(chips, "solve_increment", checking)
    case = make_case(nodes=1200, fibre_angle_deg=15.0, chips=2, degradation_law="unilateral", closure_law="continuous")
    r = sim.simulate(build_model(case))
    assert len(r.chips) == 2
    assert checked and max(checked) > r.chips[0].advance_mm  # offsets in play after the removal


def test_a_point_that_fails_further_keeps_the_strain_its_cracks_closed_at(model):
    f = model.failure
    p, state, shut, eps_star = _sheared_then_shut(model)
    assert shut.closure.bits[p] & MATRIX_CLOSED
    np.testing.assert_allclose(shut.closure.strain[p], eps_star, atol=1e-12)
    # the point fails across the fibres too, its closure bits unchanged
    failed = replace(shut, modes=np.where(np.arange(model.region.n_points) == p, SHEAR | TRANSVERSE, shut.modes))
    eps = strains(model.region, _uniform(model, eps_star))
    was, changed = shut.modes != 0, failed.modes != shut.modes
    table = f.stiffness_table

    def stiffness_of(bits, points):
        return table[failed.modes[points] * N_CLOSURE + bits]

    after = f.closure.carried(shut.closure, replace(shut.closure), eps, was, changed, stiffness_of)
    np.testing.assert_allclose(after.strain[p], shut.closure.strain[p])
    A = stiffness_of(shut.closure.bits[[p]], np.array([p]))[0] - stiffness_of(np.zeros(1, np.int64), np.array([p]))[0]
    np.testing.assert_allclose(after.stress[p], -A @ shut.closure.strain[p], rtol=1e-12)
