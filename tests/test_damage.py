"""Failure criteria per mode, the crack-band damage law, and the gridded nonlocal average."""

import numpy as np
import pytest

from efgcut.discretisation import nonlocal_average
from efgcut.discretisation.neighbourhood import GriddedAverage
from efgcut.material import UD_GFRP_STRENGTHS as S
from efgcut.material.damage import (
    CRITERIA,
    FC,
    FT,
    MC,
    MT,
    Criterion,
    damage_from_index,
    dissipated_energy_density,
    failure_indices,
    softening_beta,
)

UNIAXIAL = {FT: [S.XT, 0, 0], FC: [-S.XC, 0, 0], MT: [0, S.YT, 0], MC: [0, -S.YC, 0]}


@pytest.mark.parametrize("criterion", CRITERIA)
def test_each_strength_is_the_initiation_of_its_mode(criterion):
    r = Criterion(criterion).indices(np.array(list(UNIAXIAL.values()), float), S)
    for row, mode in enumerate(UNIAXIAL):
        assert r[row, mode] == pytest.approx(1.0, rel=1e-12)
    # pure shear at S12 initiates (the shear mode, or the matrix modes for Hashin and LaRC03)
    assert failure_indices(np.array([[0.0, 0.0, S.S12]]), S, criterion).max() == pytest.approx(1.0)


@pytest.mark.parametrize("criterion", ["max-stress", "hashin"])
def test_indices_scale_with_the_stress(criterion):
    """The index is the factor by which the stress exceeds its initiating value on a radial path."""
    rng = np.random.default_rng(1)
    sigma = rng.normal(scale=[400, 40, 20], size=(200, 3))
    r1 = failure_indices(sigma, S, criterion)
    r2 = failure_indices(2.5 * sigma, S, criterion)
    assert np.allclose(r2, 2.5 * r1, rtol=1e-12, atol=1e-12)
    # and the scaled stress sigma / r sits on the criterion: its index is 1
    k = np.argmax(r1, axis=1)
    on = failure_indices(sigma / r1.max(axis=1, keepdims=True), S, criterion)
    assert np.allclose(on[np.arange(len(k)), k], 1.0)


def test_hashin_matrix_compression_with_st_half_yc_is_quadratic():
    sigma = np.array([[0.0, -60.0, 15.0]])
    r = failure_indices(sigma, S, "hashin")[0, MC]
    assert r == pytest.approx(np.sqrt((60 / S.YC) ** 2 + (15 / S.S12) ** 2))


def test_larc03_matrix_compression_fracture_plane():
    """Under pure transverse compression the fracture plane is at alpha0 = 53 deg (LaRC03 #2), so
    the index at -YC is 1 by the choice of S_T."""
    r = failure_indices(np.array([[0.0, -S.YC, 0.0], [0.0, -0.5 * S.YC, 0.0]]), S, "larc03")[:, MC]
    assert r == pytest.approx([1.0, 0.5], rel=2e-4)  # the angle search is on a 0.5 deg grid


def test_damage_law_and_its_dissipated_energy():
    G, E, X, band = 1.0, 12_000.0, 59.0, 0.01
    beta = softening_beta(band, X, E, G)
    assert beta == pytest.approx(band * X**2 / (2 * G * E))
    r = np.array([0.5, 1.0, 1.5, 10.0, 1.0 / beta, 2.0 / beta])
    d = damage_from_index(r, beta)
    assert d[0] == 0.0 and d[1] == 0.0
    assert np.all(np.diff(d) >= 0) and d[-2] == pytest.approx(1.0) and d[-1] == 1.0
    # fully damaged: G / l_c per unit volume, whatever the band
    for l_c in (0.002, 0.01, 0.05):
        b = softening_beta(l_c, X, E, G)
        assert dissipated_energy_density(np.array(1.0), b, X, E) == pytest.approx(G / l_c, rel=1e-12)
    # and the energy grows monotonically with the damage
    dd = np.linspace(0, 1, 11)
    w = dissipated_energy_density(dd, beta, X, E)
    assert w[0] == 0.0 and np.all(np.diff(w) > 0)


def _grid_points(n):
    g = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(g, g)
    return np.column_stack([X.ravel(), Y.ravel()]), np.full(n * n, 1.0 / n**2)


def test_gridded_average_keeps_constants_and_linear_fields_and_matches_the_direct_average():
    p, w = _grid_points(80)
    A = GriddedAverage.build(p, p, w, 0.05, (0.0, 1.0, 0.0, 1.0))
    assert np.allclose(A @ np.full(len(p), 3.0), 3.0, rtol=1e-12)
    inner = (np.abs(p - 0.5) < 0.35).all(axis=1)
    linear = 2.0 * p[:, 0] - p[:, 1]
    assert np.abs((A @ linear) - linear)[inner].max() < 2e-3
    f = np.sin(3 * p[:, 0]) + p[:, 1] ** 2
    direct = nonlocal_average(p, w, p, 0.05)
    assert np.abs((A @ f) - (direct @ f))[inner].max() < 1e-3


def test_a_gridded_average_retargeted_is_the_one_built_at_those_targets():
    """The averaged sampler reads the cutting plane and the integration points from one grid
    pass (`grid_values`, `retargeted`): the same numbers as building each average apart."""
    p, w = _grid_points(60)
    box = (0.0, 1.0, 0.0, 1.0)
    plane = np.column_stack([np.linspace(0.02, 0.98, 37), np.full(37, 0.41)])
    points = GriddedAverage.build(p, p, w, 0.05, box)
    apart = GriddedAverage.build(plane, p, w, 0.05, box)
    shared = points.retargeted(plane)
    f = np.column_stack([np.sin(3 * p[:, 0]) + p[:, 1] ** 2, p[:, 0] * p[:, 1], np.cos(p[:, 1])])
    assert np.array_equal(shared @ f, apart @ f)
    grid = points.grid_values(f)
    assert np.array_equal(shared.interpolate @ grid, apart @ f)
    assert np.array_equal(points.interpolate @ grid, points @ f)


def test_gridded_average_memory_grows_linearly_with_the_points():
    def sizes(n):
        p, w = _grid_points(n)
        return GriddedAverage.build(p, p, w, 0.05, (0.0, 1.0, 0.0, 1.0)).nnz, p, w

    g1, g2 = sizes(100)[0], sizes(200)[0]
    assert g2 / g1 < 1.5  # 4 x the points: the grid part stays, the per-point parts grow
    _, p1, w1 = sizes(60)
    _, p2, w2 = sizes(120)
    direct = nonlocal_average(p2, w2, p2, 0.05).nnz / nonlocal_average(p1, w1, p1, 0.05).nnz
    assert direct > 12  # the direct operator grows with the square of the density


@pytest.mark.parametrize("criterion", ["hashin", "larc03"])
def test_shear_failure_under_hashin_and_larc03_is_classified_as_shear(criterion):
    """Neither criterion has a shear mode: pure in-plane shear at 1.2 S12 trips Hashin's fibre
    tension and LaRC03's matrix or kinking modes, but the point has failed in shear."""
    from efgcut.cutting.failure import classified_modes
    from efgcut.material import LONGITUDINAL, SHEAR, TRANSVERSE

    sigma = np.array(
        [[1.0, 0.0, 1.2 * S.S12], [-1.0, 0.0, 1.2 * S.S12], [1.1 * S.XT, 0.0, 0.0], [0.0, 1.1 * S.YT, 0.0]]
    )
    modes = classified_modes(Criterion(criterion).indices(sigma, S) >= 1.0, sigma, S)
    assert list(modes[:2]) == [SHEAR, SHEAR]
    assert modes[2] & LONGITUDINAL and not modes[2] & SHEAR
    assert modes[3] == TRANSVERSE


def test_a_crack_band_too_wide_for_its_energy_is_refused():
    from efgcut.cutting.config import make_case
    from efgcut.cutting.model import build_model
    from efgcut.errors import SettingError

    with pytest.raises(SettingError, match="G_mt"):
        build_model(make_case(nodes=1200, failure_model="progressive", G_mt=1e-4))


def test_a_point_on_the_far_edge_of_the_grid_is_averaged():
    p = np.array([[0.0, 0.0], [1.0, 1.0], [0.5, 0.5]])
    A = GriddedAverage.build(p, p, np.ones(3), 0.25, (0.0, 1.0, 0.0, 1.0))
    assert np.all(np.asarray(A.gather.sum(axis=0)).ravel() == 1.0)


def test_nonlocal_failure_load_of_a_cracked_plate_converges_and_the_local_one_does_not():
    """At the tip of a crack sigma_yy ~ r^(-1/2): the load at which the local stress reaches the
    strength falls without limit as the cloud is refined (x 0.5 over a 4 x finer spacing), the
    load on the stress averaged over 0.2 mm converges (measured: 0.00818, 0.00835, 0.00843 mm)."""
    from efgcut.verification.notch import failure_loads

    loads = [failure_loads(h) for h in (0.05, 0.025, 0.0125)]
    local = np.array([r.local_load for r in loads])
    nonlocal_ = np.array([r.nonlocal_load for r in loads])
    assert local[-1] < 0.6 * local[0]
    assert nonlocal_.max() / nonlocal_.min() - 1.0 < 0.05
    steps = np.abs(np.diff(nonlocal_))
    assert steps[1] < 0.75 * steps[0]  # the changes shrink: a converging sequence


def test_subsurface_damage_depth_per_mode_and_column():
    from efgcut.cutting.failure import subsurface_damage
    from efgcut.material import LONGITUDINAL, SEPARATION, SHEAR, TRANSVERSE

    y_cut = 4.8
    points = np.array([[0.01, 4.79], [0.012, 4.75], [0.05, 4.70], [0.05, 4.9], [0.09, 4.8], [0.2, 4.0]])
    modes = np.array([SHEAR, TRANSVERSE, SHEAR | LONGITUDINAL, SHEAR, SEPARATION | SHEAR, 0])
    d = subsurface_damage(points, modes, y_cut, column_mm=0.02)
    # shear below the plane: 0.01 deep in column 0, 0.10 deep in column 2 (the point above the
    # plane and the one on it do not count)
    assert d["shear"]["max_mm"] == pytest.approx(0.10)
    assert d["shear"]["mean_mm"] == pytest.approx(0.055)
    assert d["transverse"] == {"max_mm": pytest.approx(0.05), "mean_mm": pytest.approx(0.05)}
    assert d["longitudinal"]["max_mm"] == pytest.approx(0.10)
    # any mode: column 0 deepest 0.05 (transverse), column 2 0.10
    assert d["any"]["mean_mm"] == pytest.approx(0.075)
    none = subsurface_damage(points, np.zeros(len(points), np.int64), y_cut, 0.02)
    assert none["any"] == {"max_mm": 0.0, "mean_mm": 0.0}
