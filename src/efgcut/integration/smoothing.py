"""Strain smoothing on sub-cells: a gradient that satisfies the divergence theorem discretely.

On sub-cell s (area A_s, boundary edges e with outward normal n_e),
    grad~ Phi_I(s) = (1 / A_s) * sum_e sum_g w_g |e| n_e Phi_I(x_eg).
Because every interior edge is shared by two sub-cells with opposite normals and identical points,
sum_s A_s grad~ Phi_I equals the boundary integral of Phi_I n exactly: the linear integration
constraint of Chen, Wu, Yoon and You (2001) and Chen, Hillman and Ruter (2013). With MLS shape
functions that reproduce linear fields, grad~ of a linear field is its exact gradient, so the
Galerkin solution passes the linear patch test to round-off, and the stiffness stays symmetric.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .quadrature import EdgePoints, SubcellMesh


def smoothing_operators(mesh: SubcellMesh, pts: EdgePoints, n_gauss: int) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Sparse (n_sub x n_edge_points) maps from values at edge points to smoothed x and y gradients.

    pts must hold n_gauss points on every edge of mesh, in edge order (edge_points(mesh, all, n)).
    """
    n_sub = len(mesh.quads)
    e = mesh.subcell_edges  # (n_sub, 4)
    a = mesh.vertices[mesh.edges[e, 0]]
    b = mesh.vertices[mesh.edges[e, 1]]
    d = (b - a) * mesh.subcell_signs[..., None]  # counter-clockwise direction, (n_sub, 4, 2)
    scale = pts.unit_weights[:n_gauss][None, None, :] / mesh.areas[:, None, None]  # (n_sub, 1, n_g)
    cols = (e[..., None] * n_gauss + np.arange(n_gauss)).ravel()
    rows = np.repeat(np.arange(n_sub), 4 * n_gauss)
    shape = (n_sub, len(pts.points))
    sx = sp.csr_matrix(((d[..., 1:2] * scale).ravel(), (rows, cols)), shape=shape)
    sy = sp.csr_matrix(((-d[..., 0:1] * scale).ravel(), (rows, cols)), shape=shape)
    return sx, sy
