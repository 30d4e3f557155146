"""Which nodes' supports cover which evaluation points: a k-d tree search, padded per point.

Node I covers point x when x lies strictly inside its support:
- circular support:     |x - x_I| < R_I
- rectangular support:  |x - x_I| < R_Ix and |y - y_I| < R_Iy (tensor product)
A point on the support's edge has zero weight, so it is not a neighbour.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import SettingError

SUPPORTS = ("circular", "rectangular")


@dataclass(frozen=True)
class Neighbours:
    """Neighbour lists of many points, padded to the largest count.

    indices: (n_points, k_max) node indices, -1 where padded.
    counts:  (n_points,) number of covering nodes per point.
    """

    indices: np.ndarray
    counts: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        return self.indices >= 0


def validate_radii(radii: np.ndarray, n_nodes: int, support: str) -> np.ndarray:
    """Check support radii and return them as (N,) for circular or (N, 2) for rectangular."""
    if support not in SUPPORTS:
        raise SettingError("support", f"unknown support shape {support!r}", f"use one of {list(SUPPORTS)}")
    radii = np.asarray(radii, dtype=float)
    if radii.ndim == 0:
        radii = np.full(n_nodes, float(radii))
    if support == "rectangular" and radii.ndim == 1:
        radii = np.column_stack([radii, radii])
    expected = (n_nodes,) if support == "circular" else (n_nodes, 2)
    if radii.shape != expected:
        raise SettingError(
            "support radii", f"shape {radii.shape} does not match {expected}", "give one radius per node"
        )
    if not np.all(np.isfinite(radii)) or np.any(radii <= 0):
        raise SettingError("d_max", "support radii must be finite and > 0", "use d_max > 0 (typically 1.5 to 3)")
    return radii


def validate_points(points: np.ndarray, what: str) -> np.ndarray:
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise SettingError(
            what, f"expected an (n, 2) array of coordinates, got shape {points.shape}", "pass x, y columns"
        )
    if not np.all(np.isfinite(points)):
        bad = np.flatnonzero(~np.all(np.isfinite(points), axis=1))
        raise SettingError(
            what,
            f"{bad.size} non-finite coordinates (first at row {bad[0]}: {points[bad[0]].tolist()})",
            "remove or repair NaN/inf coordinates",
        )
    return points


def find_neighbours(points: np.ndarray, nodes: np.ndarray, radii: np.ndarray, support: str = "circular") -> Neighbours:
    """Nodes whose support covers each point, by a k-d tree over the points queried per node."""
    points = validate_points(points, "evaluation points")
    nodes = validate_points(nodes, "nodes")
    radii = validate_radii(radii, len(nodes), support)
    n_points = len(points)
    if support == "circular":
        point_idx, node_idx = _candidates(points, nodes, radii, 2.0)
    else:
        # Elongated supports: group nodes by aspect ratio (powers of 2) and search each group in
        # coordinates stretched to make its supports nearly square, so that the candidates from
        # the Chebyshev ball are at most about twice the true neighbours.
        aspect = np.round(np.log2(radii[:, 0] / radii[:, 1])).astype(int)
        parts = []
        for a in np.unique(aspect):
            sel = np.flatnonzero(aspect == a)
            stretch = np.array([1.0, 2.0**a])
            p_idx, n_loc = _candidates(
                points * stretch, nodes[sel] * stretch, (radii[sel] * stretch).max(axis=1), np.inf
            )
            parts.append((p_idx, sel[n_loc]))
        point_idx = np.concatenate([q for q, _ in parts])
        node_idx = np.concatenate([n for _, n in parts])
    delta = points[point_idx] - nodes[node_idx]
    if support == "circular":
        inside = np.einsum("ij,ij->i", delta, delta) < radii[node_idx] ** 2
    else:
        inside = np.all(np.abs(delta) < radii[node_idx], axis=1)
    point_idx, node_idx = point_idx[inside], node_idx[inside]
    return _pad(point_idx, node_idx, n_points)


def _candidates(points, nodes, reach, norm):
    """(point, node) pairs within reach of each node; per-node queries handle per-node radii exactly."""
    hits = cKDTree(points).query_ball_point(nodes, r=reach, p=norm, return_sorted=False)
    lengths = np.fromiter(map(len, hits), dtype=np.intp, count=len(nodes))
    point_idx = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.intp, count=int(lengths.sum()))
    return point_idx, np.repeat(np.arange(len(nodes)), lengths)


def _pad(point_idx: np.ndarray, node_idx: np.ndarray, n_points: int) -> Neighbours:
    order = np.lexsort((node_idx, point_idx))
    point_idx, node_idx = point_idx[order], node_idx[order]
    counts = np.bincount(point_idx, minlength=n_points)
    k_max = int(counts.max()) if n_points and counts.size else 0
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(point_idx.size) - starts[point_idx]
    indices = np.full((n_points, max(k_max, 1)), -1, dtype=np.intp)
    indices[point_idx, slot] = node_idx
    return Neighbours(indices=indices, counts=counts)


def find_neighbours_brute_force(
    points: np.ndarray, nodes: np.ndarray, radii: np.ndarray, support: str = "circular"
) -> Neighbours:
    """All-pairs reference for tests; O(n_points * n_nodes) memory."""
    points = np.asarray(points, float)
    radii = validate_radii(radii, len(nodes), support)
    delta = points[:, None, :] - np.asarray(nodes, float)[None, :, :]
    if support == "circular":
        inside = np.einsum("pnk,pnk->pn", delta, delta) < radii[None, :] ** 2
    else:
        inside = np.all(np.abs(delta) < radii[None, :, :], axis=2)
    p, n = np.nonzero(inside)
    return _pad(p, n, len(points))
