"""The grid lines a case's settings fix, and the node count and finest cell that follow: arithmetic
on the settings alone (no cells, no cloud), so that validation (a failure length below the
cloud's resolution), the resource estimate and a sweep's case identity can read them before
anything is built. `efgcut.cutting.geometry` builds the cells and the cloud on these lines."""

from __future__ import annotations

import functools
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .case import CuttingCase

__all__ = ["GRID_SETTINGS", "finest_spacing", "graded_lines", "grid_lines", "node_count"]


#: The settings that fix the grid lines (grid_lines): with `nodes`, all that fixes the cloud.
GRID_SETTINGS = (
    "depth_mm",
    "length_mm",
    "height_mm",
    "tool_start_mm",
    "fine_behind_mm",
    "fine_ahead_mm",
    "fine_below_mm",
    "grading",
    "rake_deg",
    "step_face",
)


def graded_lines(
    start: float, end: float, fine_lo: float, fine_hi: float, h: float, ratio: float, h_max: float
) -> np.ndarray:
    """Increasing coordinates from start to end: spacing h on [fine_lo, fine_hi], growing by ratio outside.

    fine_lo and fine_hi are grid lines; the graded parts are scaled so that they end exactly on
    start and end.
    """
    n_fine = max(1, int(round((fine_hi - fine_lo) / h)))
    fine = np.linspace(fine_lo, fine_hi, n_fine + 1)

    def grow(length: float) -> np.ndarray:
        if length <= 1e-12:
            return np.zeros(0)
        steps, total, step = [], 0.0, h
        while total < length - 1e-12:
            step = min(step * ratio, h_max)
            steps.append(step)
            total += step
        steps = np.array(steps) * (length / total)
        return np.cumsum(steps)

    left = fine_lo - grow(fine_lo - start)[::-1]
    right = fine_hi + grow(end - fine_hi)
    return np.concatenate([left, fine, right])


def finest_spacing(case: CuttingCase) -> float:
    """The finest cell size (mm) of the cloud built for case.nodes: found by bisection on the node
    count, which follows from the grid lines without building the cloud. Two node counts that give
    the same spacing build the same cloud. Computed once per cloud (validation, the workpiece and
    a sweep's case ids all ask for it)."""
    return _finest_spacing(tuple(getattr(case, k) for k in (*GRID_SETTINGS, "nodes")))


@functools.lru_cache(maxsize=4096)
def _finest_spacing(cloud: tuple) -> float:
    case = SimpleNamespace(**dict(zip((*GRID_SETTINGS, "nodes"), cloud)))
    lo, hi = case.depth_mm / 200.0, case.depth_mm
    best = None
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        n = node_count(*grid_lines(case, mid))
        if best is None or abs(n - case.nodes) < abs(best[1] - case.nodes):
            best = (mid, n)
        if abs(n - case.nodes) <= 0.01 * case.nodes or hi / lo < 1 + 1e-9:
            break
        lo, hi = (mid, hi) if n > case.nodes else (lo, mid)
    return float(best[0])


def grid_lines(case: CuttingCase, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Grid lines of the lower block (xs, ys_low), the chip layer's columns xi and its row count
    at finest spacing h: all that the node count needs, without building cells."""
    a, L, H, x0 = case.depth_mm, case.length_mm, case.height_mm, case.tool_start_mm
    yc = H - a
    n_layer = max(2, int(round(a / h)))
    hy = a / n_layer  # the chip layer holds a whole number of rows
    h_max = max(16 * h, 0.05 * min(L, H))
    xs = graded_lines(0.0, L, x0 - case.fine_behind_mm, x0 + case.fine_ahead_mm, h, case.grading, h_max)
    xs = np.unique(np.concatenate([[0.0, x0, L], xs[(xs > 1e-12) & (xs < L - 1e-12)]]))
    ys_low = graded_lines(0.0, yc, yc - case.fine_below_mm, yc, hy, case.grading, h_max)
    ys_low = np.unique(np.concatenate([[0.0], ys_low[(ys_low > 1e-12) & (ys_low < yc - 1e-12)], [yc]]))
    xi = xs[xs >= x0 - 1e-12]
    return xs, ys_low, xi, n_layer


def node_count(xs: np.ndarray, ys_low: np.ndarray, xi: np.ndarray, n_layer: int) -> int:
    """Nodes of the cloud on these grid lines (`grid_lines`): cell centres + boundary-edge
    midpoints + the six corners of the stepped outline."""
    nx, ny, nu = len(xs) - 1, len(ys_low) - 1, len(xi) - 1
    cells = nx * ny + nu * n_layer
    boundary = nx + 2 * ny + n_layer + (nx - nu) + n_layer + nu  # bottom, sides, right of layer, machined, step, top
    return cells + boundary + 6
