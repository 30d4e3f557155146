"""Crack closure for the unilateral degradation law (`degradation_law = "unilateral"`).

A damaged point's stiffness depends on whether its cracks are open or closed (the law:
`efgcut.material.failure.unilateral_factors`, docs/model.md sec. 5.3). Which they are is part of
the failure state: the closure bits of every damaged point, evaluated with the criteria on each
converged field, so that a bit that changes re-equilibrates the increment like any stiffness
change. Two guards keep a point from flipping back and forth (chattering): a bit changes only
when the strain across the crack passes a hysteresis band beyond zero, and a point's bits change
at most `MAX_FLIPS` times at one advance (the failure checks and re-equilibrations of one
increment); after that they stay as they are until the tool moves on. Without the second guard
a point whose closed stiffness opens it and whose open stiffness closes it again cycles until
max_failure_loops (measured: docs/model.md sec. 5.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...material import RotatedMaterial, Strengths, closure_flags

#: The hysteresis band of each crack family, as a fraction of the family's tensile initiation
#: strain (X_T / E1 across a fibre crack, Y_T / E2 across a matrix crack and the cutting plane).
CLOSURE_BAND = 0.01
#: Changes of a point's closure bits allowed at one advance (a change and its reversal).
MAX_FLIPS = 2


@dataclass(frozen=True)
class ClosureState:
    """The closure part of a failure state: bits (n_ip,) of the damaged points, and flips (n_ip,)
    how often each point's bits changed at the advance `at` (mm)."""

    bits: np.ndarray
    flips: np.ndarray
    at: float = -np.inf

    @classmethod
    def initial(cls, n: int) -> ClosureState:
        return cls(np.zeros(n, np.int64), np.zeros(n, np.int64))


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
        self,
        eps_xy: np.ndarray,
        previous: ClosureState,
        was_damaged: np.ndarray,
        damaged: np.ndarray,
        advance: float,
        removed: np.ndarray | None = None,
    ) -> ClosureState:
        """The closure of the points damaged now (bits 0 elsewhere) at strains eps_xy (n, 3) in
        x-y axes; was_damaged: the points damaged before (their bits keep the hysteresis and the
        flip limit; the others take the plain sign); removed: points whose bits stay as they were."""
        n = len(eps_xy)
        bits = np.zeros(n, np.int64)
        at = np.flatnonzero(damaged)
        if at.size:
            eps = eps_xy[at]
            bits[at] = closure_flags(
                self.material.to_material_strains(eps), eps[:, 1], previous.bits[at], ~was_damaged[at], self.band
            )
        flips = previous.flips if advance == previous.at else np.zeros(n, np.int64)
        keep = flips >= MAX_FLIPS
        if removed is not None:
            keep = keep | removed
        bits = np.where(keep, previous.bits, bits)
        flips = flips + ((bits != previous.bits) & was_damaged)
        return ClosureState(bits, flips, advance)
