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
from ..integration import (INTEGRATION_RULES, BoundaryQuadrature, boundary_quadrature, edge_points, gauss_points,
                           smoothing_operators, subdivide)
from ..shape.mls import DEFAULT_MIN_RCOND, ShapeFunctions, shape_functions
from ..shape.neighbours import validate_points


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
    and interleaved columns (u_x, u_y) per node.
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
    boundary: Boundary
    timings: dict = field(default_factory=dict, compare=False)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_dof(self) -> int:
        return 2 * len(self.nodes)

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


def build_region(
    nodes: np.ndarray,
    cells: Cells,
    d_max: float = 2.0,
    weight: str = "cubic",
    support: str = "circular",
    integration: str = "smoothed",
    order: int = 2,
    edge_gauss: int = 2,
    min_rcond: float = DEFAULT_MIN_RCOND,
) -> Region:
    """Precompute the EFG discretisation of nodes on background cells.

    integration: 'smoothed' (default; strain smoothing on order x order sub-cells per cell, passes
    the patch test) or 'gauss' (order x order Gauss points per cell, the seed's rule for order 2).
    """
    nodes = validate_points(nodes, "nodes")
    if integration not in INTEGRATION_RULES:
        raise SettingError("integration", f"unknown rule {integration!r}", f"use one of {list(INTEGRATION_RULES)}")
    if len(nodes) < 3:
        raise SettingError("nodes", f"{len(nodes)} node(s) given", "use at least 3 nodes not on one line")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    radii = support_radii(nodes, cells, d_max)
    mesh = subdivide(cells, order)
    bq = boundary_quadrature(mesh, edge_gauss)
    timings["cells"] = time.perf_counter() - t0

    def evaluate(points, derivatives):
        t = time.perf_counter()
        try:
            return shape_functions(points, nodes, radii, weight, support, derivatives, min_rcond)
        except SingularMomentMatrixError as err:
            raise err.with_d_max(d_max) from None
        finally:
            timings["shape_functions"] = timings.get("shape_functions", 0.0) + time.perf_counter() - t

    if integration == "smoothed":
        ep = edge_points(mesh, np.arange(len(mesh.edges)), edge_gauss)
        phi_edges = evaluate(ep.points, False).sparse()
        t = time.perf_counter()
        sx, sy = smoothing_operators(mesh, ep, edge_gauss)
        grad_x, grad_y = (sx @ phi_edges).tocsr(), (sy @ phi_edges).tocsr()
        rows = (mesh.boundary_edges[:, None] * edge_gauss + np.arange(edge_gauss)).ravel()
        phi_boundary = phi_edges[rows]
        points, weights = mesh.centroids, mesh.areas
        phi = evaluate(points, False).sparse()
        timings["smoothing"] = time.perf_counter() - t
    else:
        gp = gauss_points(cells, order)
        sf = evaluate(gp.points, True)
        points, weights = gp.points, gp.weights
        phi, grad_x, grad_y = sf.sparse("phi"), sf.sparse("dphi_dx"), sf.sparse("dphi_dy")
        phi_boundary = evaluate(bq.points, False).sparse()
    t = time.perf_counter()
    B = strain_operator(grad_x, grad_y)
    timings["strain_operator"] = time.perf_counter() - t
    return Region(
        nodes=nodes, radii=radii, cells=cells, d_max=float(d_max), weight=weight, support=support,
        integration=integration, order=int(order), points=points, weights=weights, phi=phi,
        grad_x=grad_x, grad_y=grad_y, strain_operator=B, boundary=Boundary(bq, phi_boundary.tocsr()),
        timings=timings,
    )
