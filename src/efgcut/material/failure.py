"""The paper's failure criteria and instant stiffness degradation (docs/model.md, sec. 5).

Failure modes are bit flags per integration point; the stiffness factors of a point are the
smallest factor of each property over its failed modes (Table 2 of Kahwash, Shyha and Maheri,
2017), so degradation never stiffens. The failure models that use them, and the chip test, are
in `efgcut.cutting.failure`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .library import UD_GFRP_DATA
from .orthotropic import Strengths

LONGITUDINAL, TRANSVERSE, SHEAR, SEPARATION = 1, 2, 4, 8


def primary_index(sigma_xy: np.ndarray, normal_strength: float, shear_strength: float) -> np.ndarray:
    """The paper's eq. (21): F_p = sqrt((sigma_yy / F_n)^2 + (tau_xy / F_s)^2) on the cutting plane."""
    return np.sqrt((sigma_xy[..., 1] / normal_strength) ** 2 + (sigma_xy[..., 2] / shear_strength) ** 2)


def max_stress_modes(sigma_material: np.ndarray, s: Strengths) -> np.ndarray:
    """The paper's eq. (22) in material axes: the modes (bit flags) each point violates, (n,) int."""
    s11, s22, t12 = sigma_material[..., 0], sigma_material[..., 1], sigma_material[..., 2]
    modes = np.where((s11 > s.XT) | (s11 < -s.XC), LONGITUDINAL, 0)
    modes |= np.where((s22 > s.YT) | (s22 < -s.YC), TRANSVERSE, 0)
    modes |= np.where(np.abs(t12) > s.S12, SHEAR, 0)
    return modes


@dataclass(frozen=True)
class Degradation:
    """Factors on (E1, E2, G12) per failure mode (the paper's Table 2). Separation on the cutting plane
    degrades as longitudinal failure (the chip is cut off the workpiece there)."""

    longitudinal: tuple[float, float, float] = UD_GFRP_DATA.degradation_longitudinal
    transverse: tuple[float, float, float] = UD_GFRP_DATA.degradation_transverse
    shear: tuple[float, float, float] = UD_GFRP_DATA.degradation_shear

    def factors(self, modes: np.ndarray) -> np.ndarray:
        """(n, 3) stiffness factors for (n,) mode flags."""
        modes = np.asarray(modes)
        f = np.ones(modes.shape + (3,))
        for flag, fac in (
            (LONGITUDINAL, self.longitudinal),
            (SEPARATION, self.longitudinal),
            (TRANSVERSE, self.transverse),
            (SHEAR, self.shear),
        ):
            hit = (modes & flag) > 0
            f[hit] = np.minimum(f[hit], fac)
        return f
