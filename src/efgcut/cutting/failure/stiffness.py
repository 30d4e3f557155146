"""The change of the assembled stiffness when failure degrades some integration points."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ...assembly import Region
from ...solver import FixedPattern
from ...solver.lowrank import eigen_terms


@dataclass(frozen=True)
class StiffnessChange:
    """The change of the elastic stiffness at some integration points: its entries on the fixed
    pattern, and the same change as U diag(g) V^T for a low-rank update of a factorisation."""

    data: np.ndarray
    U: sp.csc_matrix
    V: sp.csc_matrix
    g: np.ndarray


def stiffness_change(
    region: Region, pattern: FixedPattern, points: np.ndarray, D_old: np.ndarray, D_new: np.ndarray
) -> StiffnessChange:
    """The change of the assembled stiffness when the points' stiffness goes from D_old to D_new
    ((n, 3, 3) each), as entries on the fixed pattern and as the low-rank terms of the same
    change (the stiffness is assembled from the terms a factorisation update uses)."""
    rows = (3 * points[:, None] + np.arange(3)).ravel()
    B = region.strain_operator[rows]
    B_test = B if region.symmetric else region.test_strain_operator[rows]
    U, V, g = eigen_terms(B_test, B, region.weights[points], D_new - D_old)
    dK = U @ sp.diags(g) @ V.T
    return StiffnessChange(pattern.data_of(dK), U, V, g)
