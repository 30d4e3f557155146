"""The region: everything that depends only on the nodes and cells, computed once.

A Region holds, at every integration point, the shape functions, their (smoothed or plain)
gradients and the quadrature weight, the strain operator B, and the boundary quadrature with its
shape functions. The cutting model reuses one Region in every Newton iteration.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..discretisation.cells import Cells
from ..discretisation.nodes import support_radii
from ..errors import SettingError, SingularMomentMatrixError
from ..integration import (
    INTEGRATION_RULES,
    BoundaryQuadrature,
    SubcellMesh,
    boundary_quadrature,
    edge_points,
    gauss_points,
    smoothing_operators,
    subdivide,
)
from ..shape.mls import DEFAULT_MIN_RCOND, ShapeFunctions, shape_functions
from ..shape.neighbours import find_neighbours, validate_points


@dataclass(frozen=True)
class Boundary:
    """Boundary quadrature with the shape functions at its points (phi: n_b x n_nodes)."""

    quadrature: BoundaryQuadrature
    phi: sp.csr_matrix


@dataclass(frozen=True)
class Region:
    """Precomputed EFG discretisation of one domain.

    points, weights: integration points (Gauss points, or sub-cell centroids for 'smoothed') and
    their weights (w det J, or sub-cell areas), mm and mm^2.
    phi, grad_x, grad_y: (n_ip x n_nodes) sparse shape functions and gradients at those points.
    strain_operator: (3 n_ip x 2 n_nodes) sparse B with rows (eps_xx, eps_yy, gamma_xy) per point
    and interleaved columns (u_x, u_y) per node: the strain of u^h.
    test_strain_operator: the B of the test functions. With 'vci' it carries the consistency
    correction (Petrov-Galerkin, K = B_test^T C B is unsymmetric); otherwise it is strain_operator.
    """

    nodes: np.ndarray
    radii: np.ndarray
    cells: Cells
    d_max: float
    weight: str
    support: str
    integration: str
    order: int
    points: np.ndarray
    weights: np.ndarray
    phi: sp.csr_matrix
    grad_x: sp.csr_matrix
    grad_y: sp.csr_matrix
    strain_operator: sp.csr_matrix
    test_strain_operator: sp.csr_matrix
    boundary: Boundary
    timings: dict = field(default_factory=dict, compare=False)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_dof(self) -> int:
        return 2 * len(self.nodes)

    @property
    def symmetric(self) -> bool:
        """Whether the stiffness B_test^T C B is symmetric (all rules but 'vci')."""
        return self.test_strain_operator is self.strain_operator

    @property
    def n_points(self) -> int:
        return len(self.points)

    def shape_functions(self, points: np.ndarray, derivatives: bool = True) -> ShapeFunctions:
        """MLS shape functions of this region's nodes at arbitrary points."""
        try:
            return shape_functions(points, self.nodes, self.radii, self.weight, self.support, derivatives)
        except SingularMomentMatrixError as err:
            raise err.with_d_max(self.d_max) from None


def vector_operator(scalar: sp.spmatrix) -> sp.csr_matrix:
    """(2m x 2N) operator applying a scalar (m x N) operator to both displacement components."""
    return sp.kron(scalar, sp.identity(2), format="csr")


def strain_operator(grad_x: sp.spmatrix, grad_y: sp.spmatrix) -> sp.csr_matrix:
    """B with rows (eps_xx, eps_yy, gamma_xy) per point, columns (u_x, u_y) per node."""
    from_x = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    from_y = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    return (sp.kron(grad_x, from_x, format="csr") + sp.kron(grad_y, from_y, format="csr")).tocsr()


def consistent_gradients(phi, grad_x, grad_y, weights, phi_boundary, bq: BoundaryQuadrature):
    """Test-function gradients corrected so that the divergence theorem holds discretely.

    grad~ Phi_I(x_q) = grad Phi_I(x_q) + xi_I Phi_I(x_q), with xi_I chosen so that
    sum_q grad~ Phi_I(x_q) w_q = sum_b Phi_I(x_b) n_b w_b (the linear integration constraint,
    Chen, Hillman and Ruter 2013). Weighting the correction by Phi_I makes it vanish smoothly at the
    support's edge; on the cantilever it gave 3 x lower L2 errors than a constant correction.
    Where a node's integral of Phi_I is not clearly positive the constant correction is used.
    """
    volume = phi.T @ weights
    shape = phi.copy()
    support = phi.copy()
    support.data[:] = 1.0
    tiny = 1e-3 * (support.T @ weights)
    weak = volume <= tiny
    if np.any(weak):
        # Rare: a node whose shape function integrates to nearly zero; correct it uniformly instead.
        shape = (shape @ sp.diags(~weak * 1.0) + support @ sp.diags(weak * 1.0)).tocsr()
        volume = shape.T @ weights
    q = bq
    out = []
    for grad, normal in ((grad_x, q.normals[:, 0]), (grad_y, q.normals[:, 1])):
        residual = phi_boundary.T @ (q.weights * normal) - grad.T @ weights
        out.append((grad + shape @ sp.diags(residual / volume)).tocsr())
    return out


def cell_consistent_gradient(
    grad: sp.csr_matrix, smoothed: sp.csr_matrix, cell: np.ndarray, weights: np.ndarray, n_cells: int
) -> sp.csr_matrix:
    """Shift the point gradients in each cell so that their weighted mean is the smoothed gradient.

    grad^(x_q) = grad Phi(x_q) - mean_{q in c} grad Phi + (1/A_c) int_{dc} Phi n. The shift is
    constant per cell and vanishes on linear fields (both means are then the exact gradient), so
    the rule reproduces linear fields exactly, satisfies the divergence theorem cell by cell, keeps
    the stiffness symmetric, and keeps the within-cell variation of the Gauss rule.
    """
    n_points = len(cell)
    area = np.bincount(cell, weights=weights, minlength=n_cells)
    mean = sp.csr_matrix((weights / area[cell], (cell, np.arange(n_points))), shape=(n_cells, n_points))
    spread = sp.csr_matrix((np.ones(n_points), (np.arange(n_points), cell)), shape=(n_points, n_cells))
    return (grad + spread @ (smoothed - mean @ grad)).tocsr()


@dataclass(frozen=True)
class _Evaluator:
    """Shape functions of one cloud at any points, with the time spent in the neighbour search and
    in the MLS solve added to `timings`."""

    nodes: np.ndarray
    radii: np.ndarray
    weight: str
    support: str
    min_rcond: float
    d_max: float
    timings: dict

    def __call__(self, points: np.ndarray, derivatives: bool) -> ShapeFunctions:
        t = time.perf_counter()
        found = find_neighbours(points, self.nodes, self.radii, self.support)
        t1 = time.perf_counter()
        self.timings["neighbours"] = self.timings.get("neighbours", 0.0) + t1 - t
        try:
            return shape_functions(
                points, self.nodes, self.radii, self.weight, self.support, derivatives, self.min_rcond, found
            )
        except SingularMomentMatrixError as err:
            raise err.with_d_max(self.d_max) from None
        finally:
            self.timings["shape_functions"] = self.timings.get("shape_functions", 0.0) + time.perf_counter() - t1


def _smoothed_gradients(evaluate: _Evaluator, mesh: SubcellMesh, edge_gauss: int):
    """Boundary integrals (1/A) * int Phi n over every cell or sub-cell of `mesh`, and Phi at the
    boundary points, which are a subset of the same edge points."""
    ep = edge_points(mesh, np.arange(len(mesh.edges)), edge_gauss)
    phi_edges = evaluate(ep.points, False).sparse()
    t = time.perf_counter()
    sx, sy = smoothing_operators(mesh, ep, edge_gauss)
    rows = (mesh.boundary_edges[:, None] * edge_gauss + np.arange(edge_gauss)).ravel()
    out = (sx @ phi_edges).tocsr(), (sy @ phi_edges).tocsr(), phi_edges[rows]
    evaluate.timings["smoothing"] = time.perf_counter() - t
    return out


def _point_operators(
    evaluate: _Evaluator,
    cells: Cells,
    mesh: SubcellMesh,
    bq: BoundaryQuadrature,
    integration: str,
    order: int,
    edge_gauss: int,
):
    """Integration points, weights, and phi / gradients there (and phi on the boundary rule) of
    one integration rule."""
    if integration == "smoothed":
        grad_x, grad_y, phi_boundary = _smoothed_gradients(evaluate, mesh, edge_gauss)
        points, weights = mesh.centroids, mesh.areas
        phi = evaluate(points, False).sparse()
        return points, weights, phi, grad_x, grad_y, phi_boundary
    gp = gauss_points(cells, order)
    sf = evaluate(gp.points, True)
    points, weights = gp.points, gp.weights
    phi, grad_x, grad_y = sf.sparse("phi"), sf.sparse("dphi_dx"), sf.sparse("dphi_dy")
    if integration == "consistent":
        mean_x, mean_y, phi_boundary = _smoothed_gradients(evaluate, mesh, edge_gauss)
        grad_x = cell_consistent_gradient(grad_x, mean_x, gp.cell, weights, len(mesh.quads))
        grad_y = cell_consistent_gradient(grad_y, mean_y, gp.cell, weights, len(mesh.quads))
    else:
        phi_boundary = evaluate(bq.points, False).sparse()
    return points, weights, phi, grad_x, grad_y, phi_boundary


def build_region(
    nodes: np.ndarray,
    cells: Cells,
    d_max: float = 2.0,
    weight: str = "cubic",
    support: str = "circular",
    integration: str = "consistent",
    order: int = 2,
    edge_gauss: int = 2,
    min_rcond: float = DEFAULT_MIN_RCOND,
    support_margin: float = 1.0,
) -> Region:
    """Precompute the EFG discretisation of nodes on background cells.

    support_margin scales every support (see support_radii).
    integration (order x order Gauss points or sub-cells per cell; docs/integration.md compares them):
    - 'consistent' (default): Gauss points whose gradients are shifted cell by cell so that the
      divergence theorem holds discretely; passes the patch test to round-off on any nodes,
      symmetric stiffness, Gauss-like accuracy;
    - 'gauss': plain Gauss points, the rule of Kahwash, Shyha and Maheri for order 2; fails the patch test and stops
      converging on irregular nodes;
    - 'smoothed': strain smoothing on sub-cells (stabilised conforming integration); consistent and
      symmetric, but about 10 x the L2 error of 'consistent' on a regular cantilever;
    - 'vci': Petrov-Galerkin variationally consistent integration (Chen, Hillman and Ruter 2013);
      consistent but unsymmetric, and its L2 error stalls on jittered nodes with 2 x 2 points.
    """
    nodes = validate_points(nodes, "nodes")
    if integration not in INTEGRATION_RULES:
        raise SettingError("integration", f"unknown rule {integration!r}", f"use one of {list(INTEGRATION_RULES)}")
    if len(nodes) < 3:
        raise SettingError("nodes", f"{len(nodes)} node(s) given", "use at least 3 nodes not on one line")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    radii = support_radii(nodes, cells, d_max, support, support_margin)
    # Smoothing domains: sub-cells for 'smoothed', whole cells for 'consistent'; the boundary rule
    # lives on the same edges so that loads and the consistency condition share their points.
    mesh = subdivide(cells, order if integration == "smoothed" else 1)
    bq = boundary_quadrature(mesh, edge_gauss)
    timings["cells"] = time.perf_counter() - t0
    evaluate = _Evaluator(nodes, radii, weight, support, min_rcond, d_max, timings)
    points, weights, phi, grad_x, grad_y, phi_boundary = _point_operators(
        evaluate, cells, mesh, bq, integration, order, edge_gauss
    )
    t = time.perf_counter()
    B = strain_operator(grad_x, grad_y)
    B_test = B
    if integration == "vci":
        B_test = strain_operator(*consistent_gradients(phi, grad_x, grad_y, weights, phi_boundary, bq))
    timings["strain_operator"] = time.perf_counter() - t
    return Region(
        nodes=nodes,
        radii=radii,
        cells=cells,
        d_max=float(d_max),
        weight=weight,
        support=support,
        integration=integration,
        order=int(order),
        points=points,
        weights=weights,
        phi=phi,
        grad_x=grad_x,
        grad_y=grad_y,
        strain_operator=B,
        test_strain_operator=B_test,
        boundary=Boundary(bq, phi_boundary.tocsr()),
        timings=timings,
    )
