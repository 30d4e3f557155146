"""Machining-induced damage below the machined surface, from a run's failure-mode flags."""

from __future__ import annotations

import numpy as np

from ...material import LONGITUDINAL, SHEAR, TRANSVERSE

#: The failure modes whose extent below the machined surface is reported, by name.
SUBSURFACE_MODES = {"longitudinal": LONGITUDINAL, "transverse": TRANSVERSE, "shear": SHEAR}


def subsurface_damage(points: np.ndarray, modes: np.ndarray, y_cut: float, column_mm: float) -> dict:
    """Machining-induced damage below the cutting plane y = y_cut (the machined surface-to-be),
    per failure mode and for any mode: the deepest failed point (max_mm) and the mean over
    columns of width column_mm along the cut of each column's deepest failed point (mean_mm,
    over the columns that have one); 0 where nothing below the plane failed. points: (n, 2)
    integration points, modes: (n,) failure-mode flags (separation on the plane itself does not
    count: it is the cut)."""
    depth = y_cut - points[:, 1]
    below = depth > 1e-9 * max(1.0, abs(y_cut))
    out = {}
    for name, flag in {**SUBSURFACE_MODES, "any": LONGITUDINAL | TRANSVERSE | SHEAR}.items():
        hit = below & ((modes & flag) > 0)
        if not hit.any():
            out[name] = {"max_mm": 0.0, "mean_mm": 0.0}
            continue
        column = np.floor(points[hit, 0] / column_mm).astype(np.int64)
        _, inverse = np.unique(column, return_inverse=True)
        deepest = np.zeros(inverse.max() + 1)
        np.maximum.at(deepest, inverse, depth[hit])
        out[name] = {"max_mm": float(depth[hit].max()), "mean_mm": float(deepest.mean())}
    return out
