import numpy as np
import pytest

from efgcut.assembly import (
    Dirichlet,
    assemble_stiffness,
    body_load,
    build_region,
    dirichlet_terms,
    traction_load,
)
from efgcut.discretisation import grid_nodes, structured_cells
from efgcut.errors import SettingError, SingularMomentMatrixError
from efgcut.integration import gauss_points, subdivide
from efgcut.material import UD_GFRP, isotropic
from efgcut.solver import available_backends, factorize
from efgcut.verification import checks
from efgcut.verification.cantilever import cantilever_study, convergence_rate, solve_cantilever


@pytest.fixture(scope="module")
def patch_checks():
    # computed when the test runs, not when pytest collects the module
    return checks.check_patch_tests()


def test_patch_test_default_integration(patch_checks):
    assert len(patch_checks) == 10
    failed = {
        c.name: c.metrics
        for c in patch_checks
        if not (c.passed and c.metrics["displacement_error"] <= 1e-6 and c.metrics["strain_error"] <= 1e-6)
    }
    assert not failed, failed


def test_plain_gauss_fails_patch_test_on_jittered_nodes():
    # Documents why 'consistent' is the default: the paper's plain 2 x 2 rule is off by percent.
    m = checks.patch_test(UD_GFRP, 30.0, 0.3, integration="gauss")
    assert m["strain_error"] > 1e-2


@pytest.mark.parametrize("integration", ["smoothed", "vci"])
def test_other_consistent_rules_pass_patch_test(integration):
    m = checks.patch_test(UD_GFRP, 45.0, 0.3, integration=integration)
    assert m["displacement_error"] < 1e-9 and m["strain_error"] < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("weight", ["cubic", "quartic"])
def test_cantilever_convergence(weight):
    check, study = checks.check_cantilever(weight)
    assert check.passed, check.metrics
    assert study["nodes"][-1] > 8000 and len(study["nodes"]) >= 5


@pytest.mark.parametrize("weight", ["cubic", "quartic"])
def test_cantilever_converges_at_the_required_rates_on_coarse_clouds(weight):
    # the verify check's rates on its five coarsest clouds (up to 2,425 nodes); its bound on the
    # finest error needs the finest cloud (8,695 nodes): the slow test above
    study = cantilever_study((5, 9, 13, 17, 25), weight)
    assert study["l2_rate"] >= checks.CANTILEVER_L2_RATE and study["energy_rate"] >= checks.CANTILEVER_ENERGY_RATE
    assert np.all(np.diff(study["l2_error"]) < 0) and np.all(np.diff(study["energy_error"]) < 0)


def test_cantilever_rate_helper():
    h = np.array([1.0, 0.5, 0.25])
    assert convergence_rate(h, 3 * h**2) == pytest.approx(2.0)


def test_quadrature_integrates_area_and_moments():
    xs, ys = np.linspace(0, 2, 5), np.linspace(-1, 1, 4)
    cells = structured_cells(xs, ys)
    gp = gauss_points(cells, 3)
    assert gp.weights.sum() == pytest.approx(4.0)
    assert (gp.weights * gp.points[:, 0] ** 2).sum() == pytest.approx(8.0 / 3.0 * 2)
    mesh = subdivide(cells, 2)
    assert mesh.areas.sum() == pytest.approx(4.0)
    assert len(mesh.boundary_edges) == 2 * (2 * 4 + 2 * 3)


def test_body_and_traction_loads_sum_to_resultants():
    xs = np.linspace(0, 2, 9)
    ys = np.linspace(0, 1, 5)
    region = build_region(grid_nodes(xs, ys), structured_cells(xs, ys), 2.0)
    F = body_load(region, (0.0, -3.0)).reshape(-1, 2)
    assert F.sum(axis=0) == pytest.approx([0.0, -6.0])  # partition of unity
    T = traction_load(region, (1.5, 0.0), lambda p, n: p[:, 0] > 2 - 1e-9).reshape(-1, 2)
    assert T.sum(axis=0) == pytest.approx([1.5, 0.0])


def test_empty_boundary_selection_is_a_named_error():
    xs = np.linspace(0, 1, 5)
    region = build_region(grid_nodes(xs, xs), structured_cells(xs, xs), 2.0)
    with pytest.raises(SettingError, match="boundary condition 'left'.*selects no point"):
        dirichlet_terms(region, [Dirichlet("left", lambda p, n: p[:, 0] < -1.0)], 1.0)


def test_region_reports_d_max_that_fixes_singular_moment_matrix():
    xs = np.linspace(0, 1, 6)
    with pytest.raises(SingularMomentMatrixError) as info:
        build_region(grid_nodes(xs, xs), structured_cells(xs, xs), d_max=0.6)
    assert "set d_max to at least" in str(info.value)
    suggested = float(str(info.value).split("set d_max to at least ")[1].split()[0])
    build_region(grid_nodes(xs, xs), structured_cells(xs, xs), d_max=suggested)


def test_bad_region_settings():
    xs = np.linspace(0, 1, 5)
    nodes, cells = grid_nodes(xs, xs), structured_cells(xs, xs)
    with pytest.raises(SettingError, match="d_max"):
        build_region(nodes, cells, d_max=0.0)
    with pytest.raises(SettingError, match="integration"):
        build_region(nodes, cells, integration="magic")
    with pytest.raises(SettingError, match="weight"):
        build_region(nodes, cells, weight="gauss")


@pytest.mark.parametrize("backend", ["pardiso", "cholmod", "superlu", "scipy"])
def test_backends_agree(backend):
    if backend not in available_backends():
        pytest.skip(f"{backend} is not installed")
    r = solve_cantilever(9, backend="superlu")
    s = solve_cantilever(9, backend=backend)
    assert s.l2_error == pytest.approx(r.l2_error, rel=1e-8)


def test_factorization_solves_many_right_hand_sides():
    xs = np.linspace(0, 1, 9)
    region = build_region(grid_nodes(xs, xs), structured_cells(xs, xs), 2.0)
    D = isotropic(1.0, 0.3).stiffness()
    Kd, _ = dirichlet_terms(region, [Dirichlet("bottom", lambda p, n: p[:, 1] < 1e-9)], 1.0, D=D)
    A = (assemble_stiffness(region, D) + Kd).tocsr()
    f = factorize(A)
    rhs = np.random.default_rng(0).normal(size=A.shape[0])
    for _ in range(2):
        assert np.abs(A @ f.solve(rhs) - rhs).max() < 1e-8 * np.abs(rhs).max()


def test_stiffness_is_symmetric_for_symmetric_rules():
    xs = np.linspace(0, 1, 7)
    for integration in ("consistent", "gauss", "smoothed"):
        region = build_region(grid_nodes(xs, xs), structured_cells(xs, xs), 2.0, integration=integration)
        K = assemble_stiffness(region, UD_GFRP.stiffness(30.0))
        assert region.symmetric
        assert abs(K - K.T).max() <= 1e-12 * abs(K).max()
