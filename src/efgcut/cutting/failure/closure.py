"""Crack closure for the unilateral degradation law (`degradation_law = "unilateral"`).

A damaged point's stiffness depends on whether its cracks are open or closed (the law:
`efgcut.material.failure.unilateral_factors`, docs/model.md sec. 5.3). Which they are is part of
the failure state: the closure bits of every damaged point, evaluated with the criteria on each
converged field, so that a bit that changes re-equilibrates the increment like any stiffness
change. A bit changes only when the strain across the crack passes a hysteresis band beyond
zero, which keeps a point whose strain sits near zero from flipping back and forth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...material import RotatedMaterial, Strengths, closure_flags

#: The hysteresis band of each crack family, as a fraction of the family's tensile initiation
#: strain (X_T / E1 across a fibre crack, Y_T / E2 across a matrix crack and the cutting plane).
CLOSURE_BAND = 0.01


@dataclass(frozen=True)
class CrackClosure:
    """The closure bits of the damaged points from their strains (see the module docstring).
    shear_share: the G12 factor a closed crack keeps at full damage (docs/model.md sec. 5.3)."""

    material: RotatedMaterial
    band: np.ndarray  # (3,) strains: fibre crack, matrix crack, cutting plane
    shear_share: float

    @classmethod
    def build(cls, material: RotatedMaterial, strengths: Strengths, shear_share: float) -> CrackClosure:
        m = material.material
        e11, e22 = strengths.XT / m.E1, strengths.YT / m.E2
        return cls(material, CLOSURE_BAND * np.array([e11, e22, e22]), float(shear_share))

    def update(
        self, eps_xy: np.ndarray, previous: np.ndarray | None, was_damaged: np.ndarray, damaged: np.ndarray
    ) -> np.ndarray:
        """(n,) closure bits of the points damaged now (0 elsewhere) at strains eps_xy (n, 3) in
        x-y axes; previous: the bits before (None: none), was_damaged: the points damaged before
        (their bits keep the hysteresis; the others take the plain sign)."""
        n = len(eps_xy)
        prev = np.zeros(n, np.int64) if previous is None else previous
        out = np.zeros(n, np.int64)
        at = np.flatnonzero(damaged)
        if at.size:
            eps = eps_xy[at]
            out[at] = closure_flags(
                self.material.to_material_strains(eps), eps[:, 1], prev[at], ~was_damaged[at], self.band
            )
        return out
