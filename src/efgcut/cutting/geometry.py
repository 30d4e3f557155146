"""The workpiece of an orthogonal cut: its step, graded background cells and node cloud.

Coordinates (docs/model.md, sec. 1): x along the cut (the tool moves in +x), y up; workpiece [0, L] x [0, H];
cutting plane y_c = H - a. At the start the layer above the cutting plane is gone for x left of
the step face, which runs from the tool tip (x0, y_c) along the rake face (or vertically).

Cells are a graded tensor-product grid, finest around the tool tip and through the chip layer;
the chip layer's cells are sheared to follow the inclined step face. Nodes sit at the cell centres
plus the midpoints of the boundary edges and the domain's corners: with nodes off the cell edges,
every quadrature and edge point is covered by nodes on both sides, so d_max = 1 keeps the moment
matrix invertible (the rule of thumb of Kahwash, Shyha and Maheri, 2017).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..discretisation.cells import Cells, merge_cells, structured_cells, unique_points
from ..errors import SettingError
from ..integration.quadrature import subdivide
from .config.case import CuttingCase
from .config.grid import finest_spacing, grid_lines


@dataclass(frozen=True)
class Workpiece:
    """Geometry and discretisation of the workpiece for one case."""

    case: CuttingCase
    cells: Cells
    nodes: np.ndarray
    h_fine: float

    @property
    def y_cut(self) -> float:
        return self.case.cutting_plane_y

    @property
    def x_tip(self) -> float:
        return self.case.tool_start_mm

    def step_x(self, y: np.ndarray) -> np.ndarray:
        """x of the step face at height y (y_c <= y <= H)."""
        slope = np.tan(np.deg2rad(self.case.rake_deg)) if self.case.step_face == "rake" else 0.0
        return self.x_tip - (np.asarray(y, float) - self.y_cut) * slope

    def outline(self) -> np.ndarray:
        """Domain polygon, counter-clockwise."""
        c = self.case
        return np.array(
            [
                [0.0, 0.0],
                [c.length_mm, 0.0],
                [c.length_mm, c.height_mm],
                [float(self.step_x(c.height_mm)), c.height_mm],
                [self.x_tip, self.y_cut],
                [0.0, self.y_cut],
            ]
        )

    @cached_property
    def boundary_tol(self) -> float:
        return 1e-6 * self.h_fine

    def on_step_face(self, p: np.ndarray) -> np.ndarray:
        return (p[:, 1] >= self.y_cut - self.boundary_tol) & (
            np.abs(p[:, 0] - self.step_x(p[:, 1])) < self.boundary_tol
        )

    def on_top(self, p: np.ndarray) -> np.ndarray:
        return np.abs(p[:, 1] - self.case.height_mm) < self.boundary_tol

    def on_machined_surface(self, p: np.ndarray) -> np.ndarray:
        return (np.abs(p[:, 1] - self.y_cut) < self.boundary_tol) & (p[:, 0] <= self.x_tip + self.boundary_tol)


def build_workpiece(case: CuttingCase, h_fine: float | None = None) -> Workpiece:
    """Workpiece with about case.nodes nodes (h_fine, the finest cell size in mm, by default
    `finest_spacing(case)`)."""
    return _workpiece(case, finest_spacing(case) if h_fine is None else h_fine)


def _workpiece(case: CuttingCase, h: float) -> Workpiece:
    L, x0 = case.length_mm, case.tool_start_mm
    yc = case.cutting_plane_y
    xs, ys_low, xi, n_layer = grid_lines(case, h)
    hy = case.depth_mm / n_layer
    if np.diff(xs).min() < 0.2 * h or np.diff(ys_low).min() < 0.2 * hy:
        raise SettingError(
            "nodes", "the graded grid produced a sliver cell", "change the node count or the fine zone sizes"
        )
    lower = structured_cells(xs, ys_low)
    # chip layer: columns from the step to L, sheared so that the column at x0 follows the step face
    upper = structured_cells(xi, np.linspace(yc, case.height_mm, n_layer + 1))
    v = upper.vertices.copy()
    slope = np.tan(np.deg2rad(case.rake_deg)) if case.step_face == "rake" else 0.0
    shift = -(v[:, 1] - yc) * slope
    v[:, 0] = v[:, 0] + shift * (L - v[:, 0]) / (L - x0)
    cells = merge_cells(lower, Cells(vertices=v, quads=upper.quads))
    nodes = node_cloud(cells)
    return Workpiece(case=case, cells=cells, nodes=nodes, h_fine=float(h))


def node_cloud(cells: Cells) -> np.ndarray:
    """Cell centres, boundary-edge midpoints and boundary corners (where the boundary turns)."""
    mesh = subdivide(cells, 1)
    edges = mesh.edges[mesh.boundary_edges]
    a, b = mesh.vertices[edges[:, 0]], mesh.vertices[edges[:, 1]]
    midpoints = 0.5 * (a + b)
    # corners: boundary vertices whose two boundary edges are not collinear
    ends = np.concatenate([edges[:, 0], edges[:, 1]])
    dirs = np.concatenate([b - a, a - b])
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    order = np.argsort(ends, kind="stable")
    ends, dirs = ends[order], dirs[order]
    first = np.flatnonzero(np.r_[True, ends[1:] != ends[:-1]])
    pair_ok = first + 1 < len(ends)
    first = first[pair_ok]
    same = ends[first] == ends[first + 1]
    first = first[same]
    cross = dirs[first, 0] * dirs[first + 1, 1] - dirs[first, 1] * dirs[first + 1, 0]
    corners = mesh.vertices[ends[first[np.abs(cross) > 1e-6]]]
    centres = cells.corners.mean(axis=1)
    nodes, _ = unique_points(np.concatenate([centres, midpoints, corners]))
    return nodes
