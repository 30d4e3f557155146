"""Displacement, strain and stress at any points from the nodal parameters.

The u_I are parameters, not nodal displacements: u^h(x) = sum_I Phi_I(x) u_I, also at the nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..assembly.region import Region, strain_operator, vector_operator


@dataclass(frozen=True)
class FieldValues:
    """Fields at n points: displacement (n, 2) mm; strain (n, 3) with engineering shear; stress (n, 3) MPa."""

    points: np.ndarray
    displacement: np.ndarray
    strain: np.ndarray | None = None
    stress: np.ndarray | None = None


def displacements(region: Region, u: np.ndarray, points: np.ndarray) -> np.ndarray:
    sf = region.shape_functions(points, derivatives=False)
    return (vector_operator(sf.sparse()) @ u).reshape(-1, 2)


class FieldRecovery:
    """u^h, its strain and stress at fixed points for any number of solutions: the MLS shape
    functions and their derivatives at the points are evaluated once (a run's snapshots share
    them)."""

    def __init__(self, region: Region, points: np.ndarray):
        sf = region.shape_functions(points, derivatives=True)
        self.points = np.asarray(points, float)
        self._disp = vector_operator(sf.sparse("phi"))
        self._strain = strain_operator(sf.sparse("dphi_dx"), sf.sparse("dphi_dy"))

    def __call__(self, u: np.ndarray, D: np.ndarray | None = None) -> FieldValues:
        """The fields of solution u; with D (3x3 or (n,3,3)) also the stress."""
        disp = (self._disp @ u).reshape(-1, 2)
        eps = (self._strain @ u).reshape(-1, 3)
        sig = None if D is None else np.einsum("...ij,...j->...i", D, eps)
        return FieldValues(points=self.points, displacement=disp, strain=eps, stress=sig)


def recover(region: Region, u: np.ndarray, points: np.ndarray, D: np.ndarray | None = None) -> FieldValues:
    """u^h, its strain (from the MLS derivatives at the points) and, given D (3x3 or (n,3,3)), stress."""
    return FieldRecovery(region, points)(u, D)


def nodal_displacements(region: Region, u: np.ndarray) -> np.ndarray:
    """u^h at the nodes themselves (not the parameters u_I)."""
    return displacements(region, u, region.nodes)
