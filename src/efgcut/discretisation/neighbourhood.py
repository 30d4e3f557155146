"""Neighbourhoods of scattered points: a connectivity graph and nonlocal averaging operators.

Both are generic tools on point sets (integration points, collocation points); the failure models
use them for chip detection and for averaging stresses over a material length.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class PointGraph:
    """Neighbourhood graph of points, for the connectivity of marked (e.g. failed) regions."""

    adjacency: sp.csr_matrix

    @classmethod
    def build(
        cls, points: np.ndarray, spacing: np.ndarray, reach: float = 1.6, region: np.ndarray | None = None
    ) -> PointGraph:
        """Join points closer than reach * (mean of their local spacings); only points in `region`
        (a mask; all by default) get edges, which keeps the search to the zone that can fail."""
        sel = np.arange(len(points)) if region is None else np.flatnonzero(region)
        tree = cKDTree(points[sel])
        pairs = tree.query_pairs(r=reach * float(spacing[sel].max()), output_type="ndarray")
        if len(pairs):
            pairs = sel[pairs]
            d = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
            keep = d <= reach * 0.5 * (spacing[pairs[:, 0]] + spacing[pairs[:, 1]])
            pairs = pairs[keep]
        n = len(points)
        if len(pairs):
            a = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
        else:
            a = sp.csr_matrix((n, n))
        return cls(adjacency=(a + a.T).tocsr())

    def components(self, marked: np.ndarray) -> np.ndarray:
        """(n,) label of the connected component of marked points through marked points; -1 elsewhere."""
        labels = np.full(self.adjacency.shape[0], -1)
        idx = np.flatnonzero(marked)
        if idx.size:
            _, labels[idx] = connected_components(self.adjacency[idx][:, idx], directed=False)
        return labels

    def connects(self, marked: np.ndarray, sources: np.ndarray, targets: np.ndarray) -> bool:
        """Whether marked points link any source point to any target point (all boolean masks)."""
        labels = self.components(marked)
        src = labels[sources & marked]
        tgt = labels[targets & marked]
        return bool(np.intersect1d(src, tgt).size)


def nonlocal_average(
    targets: np.ndarray,
    weights: np.ndarray,
    points: np.ndarray,
    length: float,
    identity_outside: np.ndarray | None = None,
) -> sp.csr_matrix:
    """Rows of Gaussian averages exp(-(r / length)^2), truncated at 2 length and weighted by the
    quadrature weights, of point values at each target (n_targets x n_points, rows sum to 1).
    Rows flagged in identity_outside (targets = points) keep their own value."""
    hits = cKDTree(points).query_ball_point(targets, r=2.0 * length)
    lengths = np.fromiter(map(len, hits), dtype=np.intp, count=len(targets))
    cols = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.intp, count=int(lengths.sum()))
    rows = np.repeat(np.arange(len(targets)), lengths)
    r2 = np.sum((targets[rows] - points[cols]) ** 2, axis=1)
    w = weights[cols] * np.exp(-r2 / length**2)
    W = sp.csr_matrix((w, (rows, cols)), shape=(len(targets), len(points)))
    W = sp.diags(1.0 / np.asarray(W.sum(axis=1)).ravel()) @ W
    if identity_outside is not None:
        keep = sp.diags((~identity_outside).astype(float))
        W = keep @ W + sp.diags(identity_outside.astype(float))
    return W.tocsr()


@dataclass(frozen=True)
class GriddedAverage:
    """A Gaussian average exp(-(r / length)^2) (truncated at 2 length) of point values at some
    targets, computed through a regular auxiliary grid of spacing length / cells_per_length over
    a box (x0, x1, y0, y1): the points' values are integrated cell by cell with their quadrature
    weights (gather), the cell means are convolved on the grid (convolve), and the result is
    interpolated bilinearly to the targets (interpolate): average = I @ C @ (G @ values).

    The direct operator (`nonlocal_average`) holds every pair of points within 2 length: its size
    grows with the square of the point density. This one has about one entry per point, a fixed
    number per grid cell and four per target, so its memory grows only linearly with the cloud,
    and the average it represents is a property of the continuum (the grid), not of the cloud.
    Points outside the box are ignored; targets outside it take the nearest grid values."""

    gather: sp.csr_matrix
    convolve: sp.csr_matrix
    interpolate: sp.csr_matrix
    #: the grid: its lower-left corner (x0, y0), spacing and cells along x and y
    grid: tuple[float, float, float, int, int] | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return (self.interpolate.shape[0], self.gather.shape[1])

    @property
    def nnz(self) -> int:
        return self.gather.nnz + self.convolve.nnz + self.interpolate.nnz

    def __matmul__(self, values: np.ndarray) -> np.ndarray:
        return self.interpolate @ self.grid_values(values)

    def grid_values(self, values: np.ndarray) -> np.ndarray:
        """The averages at the grid's nodes (C @ G @ values), which `interpolate` takes to the
        targets; averages at other targets on the same grid (`retargeted`) reuse them."""
        return self.convolve @ (self.gather @ values)

    def retargeted(self, targets: np.ndarray) -> GriddedAverage:
        """The same average at other targets: the same grid, gather and convolution, so that
        `grid_values` serves both."""
        if self.grid is None:
            raise ValueError("this average was not built on a grid that records its geometry")
        return replace(self, interpolate=_bilinear(targets, *self.grid))

    @classmethod
    def build(cls, targets, points, weights, length, box, cells_per_length=4) -> GriddedAverage:
        x0, x1, y0, y1 = box
        h = length / cells_per_length
        nx, ny = max(1, int(np.ceil((x1 - x0) / h))), max(1, int(np.ceil((y1 - y0) / h)))
        # cells: integrate w * value over each cell; the mean is that over the integrated weight
        # a point exactly on the far edge belongs to the last cell, not to one beyond the box
        ix = np.minimum(np.floor((points[:, 0] - x0) / h).astype(np.int64), np.where(points[:, 0] <= x1, nx - 1, nx))
        iy = np.minimum(np.floor((points[:, 1] - y0) / h).astype(np.int64), np.where(points[:, 1] <= y1, ny - 1, ny))
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        cell = iy[inside] * nx + ix[inside]
        n_cells = nx * ny
        gather = sp.csr_matrix((weights[inside], (cell, np.flatnonzero(inside))), shape=(n_cells, len(points)))
        cell_weight = np.asarray(gather.sum(axis=1)).ravel()
        # grid nodes at the cell corners; each node averages the cell means around it
        gx = x0 + h * np.arange(nx + 1)
        gy = y0 + h * np.arange(ny + 1)
        nodes = np.column_stack([np.tile(gx, ny + 1), np.repeat(gy, nx + 1)])
        centres = np.column_stack([x0 + h * (np.arange(n_cells) % nx + 0.5), y0 + h * (np.arange(n_cells) // nx + 0.5)])
        filled = np.flatnonzero(cell_weight > 0)
        hits = cKDTree(centres[filled]).query_ball_point(nodes, r=2.0 * length)
        counts = np.fromiter(map(len, hits), dtype=np.intp, count=len(nodes))
        cols = filled[np.fromiter(itertools.chain.from_iterable(hits), dtype=np.intp, count=int(counts.sum()))]
        rows = np.repeat(np.arange(len(nodes)), counts)
        r2 = np.sum((nodes[rows] - centres[cols]) ** 2, axis=1)
        # the kernel weighs each cell by the material it holds: sum_c k w_c mean_c / sum_c k w_c
        k = np.exp(-r2 / length**2)
        C = sp.csr_matrix((k, (rows, cols)), shape=(len(nodes), n_cells))
        norm = np.asarray(C @ cell_weight).ravel()
        C = sp.diags(np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 0.0)) @ C
        grid = (float(x0), float(y0), float(h), nx, ny)
        return cls(gather=gather.tocsr(), convolve=C.tocsr(), interpolate=_bilinear(targets, *grid), grid=grid)


def _bilinear(targets: np.ndarray, x0: float, y0: float, h: float, nx: int, ny: int) -> sp.csr_matrix:
    """(n_targets, (nx + 1) (ny + 1)) bilinear interpolation of a grid's node values at targets
    (those outside the grid take the nearest grid values)."""
    tx = np.clip((targets[:, 0] - x0) / h, 0.0, nx - 1e-9)
    ty = np.clip((targets[:, 1] - y0) / h, 0.0, ny - 1e-9)
    jx, jy = np.floor(tx).astype(np.int64), np.floor(ty).astype(np.int64)
    fx, fy = tx - jx, ty - jy
    corner = lambda a, b: (jy + b) * (nx + 1) + (jx + a)  # noqa: E731
    rows = np.repeat(np.arange(len(targets)), 4)
    cols = np.column_stack([corner(0, 0), corner(1, 0), corner(0, 1), corner(1, 1)]).ravel()
    vals = np.column_stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy]).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(len(targets), (nx + 1) * (ny + 1)))
