"""The strengths of the cutting plane against fibre angle, derived from the lamina strengths.

The paper's primary criterion (its eq. 21) needs a normal and a shear strength of the cutting
plane at each fibre angle (its Table 1), which the paper gives for its UD-GFRP only. For any other
material efgcut derives them (docs/model.md, sec. 5): F_n(theta) is the value of a normal stress
sigma_yy alone, and F_s(theta) that of a shear stress tau_xy alone (the weaker of its two senses),
at which the lamina fails by the Tsai-Hill criterion (Azzi and Tsai 1965; Tsai and Hahn 1980) in
material axes, with the tensile or compressive strength by the sign of each component:

    (s11 / X)^2 - s11 s22 / X^2 + (s22 / Y)^2 + (t12 / S12)^2 = 1

At theta = 0 this gives F_n = Y_T and F_s = S12, at theta = 90 F_n = X_T and F_s = S12.
"""

from __future__ import annotations

import numpy as np

from .orthotropic import Strengths, stress_rotation

#: The fibre angles (deg) of a derived table: every 5 deg over the paper's range.
DERIVED_THETA_DEG = tuple(float(t) for t in range(0, 91, 5))


def tsai_hill_scale(sigma_material: np.ndarray, s: Strengths) -> np.ndarray:
    """(n,) factor lambda at which (n, 3) material-axes stresses lambda * sigma meet the Tsai-Hill
    criterion (tensile or compressive strengths by the sign of each component)."""
    s11, s22, t12 = (np.asarray(sigma_material, float)[..., i] for i in range(3))
    X = np.where(s11 >= 0, s.XT, s.XC)
    Y = np.where(s22 >= 0, s.YT, s.YC)
    index = (s11 / X) ** 2 - s11 * s22 / X**2 + (s22 / Y) ** 2 + (t12 / s.S12) ** 2
    return 1.0 / np.sqrt(index)


def cutting_plane_strengths(s: Strengths, theta_deg=DERIVED_THETA_DEG) -> tuple[np.ndarray, np.ndarray]:
    """(F_n, F_s), MPa, at the fibre angles theta_deg: the unit normal stress sigma_yy and the unit
    shear stress tau_xy (both senses, the weaker kept) rotated into material axes and scaled to
    Tsai-Hill failure."""
    T = stress_rotation(np.asarray(theta_deg, float))
    normal = T @ np.array([0.0, 1.0, 0.0])
    shear = np.minimum(
        tsai_hill_scale(T @ np.array([0.0, 0.0, 1.0]), s), tsai_hill_scale(T @ np.array([0.0, 0.0, -1.0]), s)
    )
    return tsai_hill_scale(normal, s), shear
