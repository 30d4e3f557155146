"""Unilateral degradation (degradation_law = "unilateral"): a damaged point carries compression
across a closed crack and, across an open one, only what the symmetric law leaves it."""

import numpy as np
import pytest

from efgcut.assembly import strains
from efgcut.cutting import simulation as sim
from efgcut.cutting.config import make_case
from efgcut.cutting.failure.closure import MAX_FLIPS, ClosureState, CrackClosure
from efgcut.cutting.model import build_model
from efgcut.errors import SettingError
from efgcut.material import (
    FIBRE_CLOSED,
    LONGITUDINAL,
    MATRIX_CLOSED,
    PLANE_CLOSED,
    SEPARATION,
    SHEAR,
    TRANSVERSE,
    UD_GFRP,
    UD_GFRP_STRENGTHS,
    Degradation,
    closure_flags,
    crack_families,
    strain_rotation,
)
from efgcut.material.damage import FC, FT, MT

D = Degradation()  # the paper's Table 2
SHARE = D.transverse[2]  # what a closed crack keeps of G12 (0.2)


@pytest.mark.parametrize(
    "modes, closure, expected",
    [
        (LONGITUDINAL, FIBRE_CLOSED, (1.0, 1.0, SHARE)),  # fibre crack closed: normal stiffness back
        (LONGITUDINAL, MATRIX_CLOSED, (0.01, 0.01, 0.01)),  # the fibre crack is open
        (TRANSVERSE, MATRIX_CLOSED, (1.0, 1.0, SHARE)),
        (SHEAR, MATRIX_CLOSED, (1.0, 1.0, SHARE)),  # shear failure cracks along the fibres
        (SHEAR, FIBRE_CLOSED, (1.0, 0.01, 0.01)),
        (TRANSVERSE | LONGITUDINAL, MATRIX_CLOSED, (0.01, 0.01, 0.01)),  # one crack open: its row
        (TRANSVERSE | LONGITUDINAL, FIBRE_CLOSED | MATRIX_CLOSED, (1.0, 1.0, SHARE)),
        (SEPARATION, FIBRE_CLOSED | MATRIX_CLOSED, (0.01, 0.01, 0.01)),  # it closes with the plane
        (SEPARATION, PLANE_CLOSED, (1.0, 1.0, SHARE)),
        (0, FIBRE_CLOSED | MATRIX_CLOSED | PLANE_CLOSED, (1.0, 1.0, 1.0)),
    ],
)
def test_unilateral_factors_per_crack_family(modes, closure, expected):
    f = D.unilateral(np.array([modes]), np.array([closure]), SHARE)[0]
    assert f.tolist() == pytest.approx(expected, rel=0, abs=0)


def test_all_cracks_open_is_the_symmetric_law_exactly():
    modes = np.arange(16)
    np.testing.assert_array_equal(D.unilateral(modes, np.zeros(16, np.int64), SHARE), D.factors(modes))


def test_closure_flags_hysteresis_and_fresh_points():
    band = np.array([1e-4, 1e-4, 1e-4])
    strain = np.array([0.5e-4, -0.5e-4, 2e-4, -2e-4])
    eps = np.stack([strain, strain, np.zeros(4)], axis=1)
    all_bits = FIBRE_CLOSED | MATRIX_CLOSED | PLANE_CLOSED
    closed = closure_flags(eps, strain, np.full(4, all_bits), np.zeros(4, bool), band)
    # a closed crack opens only above +band
    assert closed.tolist() == [all_bits, all_bits, 0, all_bits]
    opened = closure_flags(eps, strain, np.zeros(4, np.int64), np.zeros(4, bool), band)
    # an open crack closes only below -band
    assert opened.tolist() == [0, 0, 0, all_bits]
    fresh = closure_flags(eps, strain, np.zeros(4, np.int64), np.ones(4, bool), band)
    assert fresh.tolist() == [0, all_bits, 0, all_bits]  # the plain sign


def test_closure_flips_at_most_max_flips_per_advance():
    c = CrackClosure.build(UD_GFRP.rotated(0.0), UD_GFRP_STRENGTHS, SHARE)  # eps_22 = eps_yy
    big = 10 * c.band.max()
    damaged = np.ones(1, bool)
    state = ClosureState.initial(1)
    state = c.update(np.array([[0.0, -big, 0.0]]), state, np.zeros(1, bool), damaged, 0.1)  # fresh: closed
    assert state.bits[0] != 0 and state.flips[0] == 0
    seen = []
    for k in range(2 * MAX_FLIPS + 2):  # the strain alternates at one advance
        state = c.update(np.array([[0.0, big if k % 2 == 0 else -big, 0.0]]), state, damaged, damaged, 0.1)
        seen.append(int(state.bits[0]))
    assert state.flips[0] == MAX_FLIPS
    assert seen[MAX_FLIPS:] == [seen[MAX_FLIPS - 1]] * (len(seen) - MAX_FLIPS)  # frozen after MAX_FLIPS
    # the tool moves on: the point may change again
    state = c.update(np.array([[0.0, big, 0.0]]), state, damaged, damaged, 0.1005)
    assert state.bits[0] == 0 and state.flips[0] == 1


def test_a_point_has_the_bits_of_its_own_crack_families_only():
    # theta 0: eps_11 = eps_xx (across a fibre crack), eps_22 = eps_yy (a matrix crack, the plane)
    c = CrackClosure.build(UD_GFRP.rotated(0.0), UD_GFRP_STRENGTHS, SHARE, "continuous")
    big = 10 * c.band.max()
    matrix = crack_families(np.array([TRANSVERSE]))
    assert matrix.tolist() == [MATRIX_CLOSED]
    assert crack_families(np.array([LONGITUDINAL | SHEAR, SEPARATION, 0])).tolist() == [
        FIBRE_CLOSED | MATRIX_CLOSED,
        PLANE_CLOSED,
        0,
    ]
    one = np.ones(1, bool)
    state = c.update(np.array([[-big, -big, 0.0]]), c.initial(1), ~one, one, 0.1, families=(0 * matrix, matrix))
    assert state.bits.tolist() == [MATRIX_CLOSED]  # all three strains compressive: only its crack
    # the strain across the fibres (a crack it does not have) turns: nothing switches or flips
    again = c.update(np.array([[big, -big, 0.0]]), state, one, one, 0.1, families=(matrix, matrix))
    assert again.bits.tolist() == [MATRIX_CLOSED] and again.flips.tolist() == [0]
    # it fails across the fibres too: the new family takes the plain sign, without the band
    both = crack_families(np.array([TRANSVERSE | LONGITUDINAL]))
    small = 0.5 * c.band[0]
    gained = c.update(np.array([[-small, -big, 0.0]]), state, one, one, 0.1, families=(matrix, both))
    assert gained.bits.tolist() == [MATRIX_CLOSED | FIBRE_CLOSED]
    # without families every damaged point has all three (what the check did before)
    assert c.update(np.array([[-big, -big, 0.0]]), c.initial(1), ~one, one, 0.1).bits.tolist() == [7]


def test_a_change_across_an_absent_family_keeps_the_closed_crack_stress():
    # a transverse (matrix) crack closed at eps*, then the strain along the fibres changes sign:
    # the point's stiffness is the same, so its eps* and offsets stay (no switch booked)
    c = CrackClosure.build(UD_GFRP.rotated(0.0), UD_GFRP_STRENGTHS, SHARE, "continuous")
    big = 10 * c.band.max()
    table = UD_GFRP.rotated(0.0).stiffness(D.unilateral(np.full(8, TRANSVERSE), np.arange(8), SHARE))

    def stiffness_of(bits, points):
        return table[bits]

    one, fam = np.ones(1, bool), crack_families(np.array([TRANSVERSE]))
    eps0 = np.array([[big, big, 0.0]])  # damaged open
    state = c.carried(
        c.initial(1),
        c.update(eps0, c.initial(1), ~one, one, 0.1, families=(0 * fam, fam)),
        eps0,
        ~one,
        one,
        stiffness_of,
    )
    eps1 = np.array([[big, -2 * big, 0.0]])  # closes at eps1
    state = c.carried(state, c.update(eps1, state, one, one, 0.2, families=(fam, fam)), eps1, one, ~one, stiffness_of)
    assert state.bits.tolist() == [MATRIX_CLOSED] and state.strain[0].tolist() == eps1[0].tolist()
    eps2 = np.array([[-big, -3 * big, 0.0]])  # along the fibres now compressive
    after = c.carried(state, c.update(eps2, state, one, one, 0.3, families=(fam, fam)), eps2, one, ~one, stiffness_of)
    np.testing.assert_array_equal(after.strain, state.strain)
    np.testing.assert_array_equal(after.stress, state.stress)
    assert np.abs(after.stress).max() > 0  # the closed crack carries its offset


def test_seed_model_refuses_unilateral_degradation():
    with pytest.raises(SettingError, match="degradation_law"):
        make_case(failure_model="seed", degradation_law="unilateral")
    assert make_case().degradation_law == "symmetric"


@pytest.fixture(scope="module")
def unilateral_model():
    return build_model(make_case(nodes=1200, fibre_angle_deg=45.0, degradation_law="unilateral"))


def _uniform(model, eps_xy):
    """Nodal parameters of the uniform strain eps_xy (xx, yy, gamma_xy): the MLS basis is
    linear, so the field and its strain are reproduced exactly."""
    x, y = model.region.nodes[:, 0], model.region.nodes[:, 1]
    u = np.empty(model.region.n_dof)
    u[0::2] = eps_xy[0] * x + 0.5 * eps_xy[2] * y
    u[1::2] = eps_xy[1] * y + 0.5 * eps_xy[2] * x
    return u


@pytest.mark.parametrize("mode", [TRANSVERSE, LONGITUDINAL, SHEAR])
def test_damaged_point_carries_compression_across_a_closed_crack_and_not_tension(unilateral_model, mode):
    """One damaged point in a uniform uniaxial strain across its crack (material axes):
    compressive, it carries the intact stress; tensile, the symmetrically degraded one."""
    m = unilateral_model
    f = m.failure
    p = int(np.flatnonzero(m.zone.chip_zone)[0])
    across = 0 if mode == LONGITUDINAL else 1  # fibre crack: axis 1; matrix and shear cracks: axis 2
    T_inv = np.linalg.inv(strain_rotation(45.0))
    D_intact = UD_GFRP.stiffness(45.0)
    D_degraded = UD_GFRP.stiffness(45.0, D.factors(np.array([mode]))[0])
    for sign, expected in ((-1.0, D_intact), (1.0, D_degraded)):
        eps_material = np.zeros(3)
        eps_material[across] = sign * 1e-3  # beyond the hysteresis band, below every strength
        u = _uniform(m, T_inv @ eps_material)
        state = f.initial_state()
        state = type(state)(**{**state.__dict__, "modes": np.where(np.arange(len(state.modes)) == p, mode, 0)})
        new = f.evaluate(u, 0.0, state)
        assert (new.modes == state.modes).all()
        eps_p = strains(m.region, u)[p]
        np.testing.assert_allclose(eps_p, T_inv @ eps_material, rtol=0, atol=1e-12)
        sigma = f.point_stiffness(new, np.array([p]))[0] @ eps_p
        np.testing.assert_allclose(sigma, expected @ eps_p, rtol=1e-12, atol=1e-12 * np.abs(sigma).max())
        # the flag is part of the state: the failure loop re-equilibrates when it changes
        assert f.changed(state, new) == (sign < 0)
        assert (p in f.changed_points(state, new)) == (sign < 0)


def test_symmetric_model_stiffness_unchanged_by_the_option():
    """With every crack open the unilateral model's stiffness is the symmetric model's exactly."""
    sym = build_model(make_case(nodes=1200, fibre_angle_deg=45.0)).failure
    uni = build_model(make_case(nodes=1200, fibre_angle_deg=45.0, degradation_law="unilateral")).failure
    assert sym.closure is None and uni.closure is not None
    s_sym, s_uni = sym.initial_state(), uni.initial_state()
    modes = np.arange(len(s_sym.modes)) % 16
    a = sym.point_stiffness(type(s_sym)(**{**s_sym.__dict__, "modes": modes}))
    b = uni.point_stiffness(type(s_uni)(**{**s_uni.__dict__, "modes": modes}))
    np.testing.assert_array_equal(a, b)


def test_progressive_closure_restores_tensile_modes_only():
    m = build_model(
        make_case(nodes=1200, fibre_angle_deg=90.0, failure_model="progressive", degradation_law="unilateral")
    )
    f = m.failure
    damage = np.zeros((4, 5))
    damage[0, MT] = 1.0  # matrix tension crack
    damage[1, FT] = 0.5  # half-damaged fibre tension
    damage[2, FC] = 1.0  # kinked fibres: compression damage stays symmetric
    damage[3, MT] = 1.0
    closure = np.array([MATRIX_CLOSED, FIBRE_CLOSED, FIBRE_CLOSED | MATRIX_CLOSED, 0])
    got = f.factors(damage, closure)
    assert got[0].tolist() == pytest.approx([1.0, 1.0, SHARE], abs=1e-15)
    assert got[1].tolist() == pytest.approx([1.0, 1.0, 1 - 0.5 * (1 - SHARE)], abs=1e-15)
    np.testing.assert_allclose(got[2:], f.factors(damage[2:]), rtol=0, atol=1e-15)


@pytest.mark.parametrize("failure_model", ["nonlocal", "progressive"])
def test_unilateral_runs_complete_a_chip(failure_model):
    r = sim.simulate(
        build_model(
            make_case(nodes=1200, fibre_angle_deg=90.0, failure_model=failure_model, degradation_law="unilateral")
        )
    )
    assert r.chip_complete
    closed = r.final.damage.closure.bits
    assert (closed[r.final.modes != 0] != 0).any()  # some broken material is carrying compression
    assert (closed[r.final.modes == 0] == 0).all() if failure_model == "nonlocal" else True
