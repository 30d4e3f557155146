"""Plane-stress orthotropic elasticity in material axes, rotated to x-y by the fibre angle.

Voigt order (xx, yy, xy) with engineering shear strain gamma_xy. The fibre angle theta is measured
from +x to the fibre direction (axis 1), counter-clockwise, in degrees (docs/model.md, sec. 1).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import SettingError


def strain_rotation(theta_deg) -> np.ndarray:
    """T_eps with eps_material = T_eps @ eps_xy (engineering shear); (..., 3, 3) for array theta."""
    t = np.deg2rad(np.asarray(theta_deg, float))
    c, s = np.cos(t), np.sin(t)
    return np.stack(
        [
            np.stack([c * c, s * s, c * s], -1),
            np.stack([s * s, c * c, -c * s], -1),
            np.stack([-2 * c * s, 2 * c * s, c * c - s * s], -1),
        ],
        -2,
    )


def stress_rotation(theta_deg) -> np.ndarray:
    """T_sig with sigma_material = T_sig @ sigma_xy; equals inv(T_eps).T."""
    t = np.deg2rad(np.asarray(theta_deg, float))
    c, s = np.cos(t), np.sin(t)
    return np.stack(
        [
            np.stack([c * c, s * s, 2 * c * s], -1),
            np.stack([s * s, c * c, -2 * c * s], -1),
            np.stack([-c * s, c * s, c * c - s * s], -1),
        ],
        -2,
    )


def rotate_stiffness(D_material: np.ndarray, theta_deg) -> np.ndarray:
    """Q-bar = T_eps^T D T_eps: a material-axes stiffness seen in x-y axes when axis 1 is at theta."""
    T = strain_rotation(theta_deg)
    return np.swapaxes(T, -1, -2) @ D_material @ T


@dataclass(frozen=True)
class OrthotropicMaterial:
    """Plane-stress orthotropic elastic constants, MPa (nu12: major Poisson ratio)."""

    E1: float
    E2: float
    nu12: float
    G12: float
    name: str = "orthotropic"

    def __post_init__(self):
        for key in ("E1", "E2", "G12"):
            value = getattr(self, key)
            if not np.isfinite(value) or value <= 0:
                raise SettingError(key, f"must be > 0 MPa, got {value!r}", "give a positive modulus")
        if not self.nu12**2 * self.E2 / self.E1 < 1.0:
            raise SettingError(
                "nu12",
                f"{self.nu12} with E2/E1 = {self.E2 / self.E1:.3g} is not positive definite",
                "need nu12^2 * E2 / E1 < 1",
            )

    @property
    def nu21(self) -> float:
        return self.nu12 * self.E2 / self.E1

    @property
    def stiffness_scale(self) -> float:
        """A modulus representative of the stiffness (the largest Young's modulus), MPa."""
        return max(self.E1, self.E2)

    def material_stiffness(self, factors: np.ndarray | None = None) -> np.ndarray:
        """Q in material axes; factors (..., 3) scale (E1, E2, G12) point by point (degradation)."""
        f = np.ones(3) if factors is None else np.asarray(factors, float)
        E1, E2, G12 = self.E1 * f[..., 0], self.E2 * f[..., 1], self.G12 * f[..., 2]
        nu21 = self.nu12 * E2 / E1
        denom = 1.0 - self.nu12 * nu21
        Q = np.zeros(f.shape[:-1] + (3, 3))
        Q[..., 0, 0] = E1 / denom
        Q[..., 1, 1] = E2 / denom
        Q[..., 0, 1] = Q[..., 1, 0] = self.nu12 * E2 / denom
        Q[..., 2, 2] = G12
        return Q

    def stiffness(self, theta_deg: float = 0.0, factors: np.ndarray | None = None) -> np.ndarray:
        """Plane-stress stiffness in x-y axes for fibres at theta_deg, (..., 3, 3)."""
        return rotate_stiffness(self.material_stiffness(factors), theta_deg)

    def rotated(self, theta_deg: float) -> RotatedMaterial:
        return RotatedMaterial(self, float(theta_deg))


@dataclass(frozen=True)
class RotatedMaterial:
    """An orthotropic material with its fibres at theta_deg: stiffness and stresses in both frames."""

    material: OrthotropicMaterial
    theta_deg: float

    def stiffness(self, factors: np.ndarray | None = None) -> np.ndarray:
        return self.material.stiffness(self.theta_deg, factors)

    def to_material_axes(self, stress_xy: np.ndarray) -> np.ndarray:
        """(..., 3) stresses (xx, yy, xy) to material axes (11, 22, 12)."""
        return np.einsum("ij,...j->...i", stress_rotation(self.theta_deg), stress_xy)

    def to_material_strains(self, strain_xy: np.ndarray) -> np.ndarray:
        """(..., 3) strains (xx, yy, gamma_xy) to material axes (11, 22, gamma_12)."""
        return np.einsum("ij,...j->...i", strain_rotation(self.theta_deg), strain_xy)

    def rotated(self, delta_deg: float) -> RotatedMaterial:
        return replace(self, theta_deg=self.theta_deg + delta_deg)


def isotropic(E: float, nu: float) -> OrthotropicMaterial:
    """The isotropic limit of the orthotropic law."""
    if not -1.0 < nu < 0.5:
        raise SettingError("nu", f"Poisson ratio {nu} out of range", "use -1 < nu < 0.5")
    return OrthotropicMaterial(E1=E, E2=E, nu12=nu, G12=E / (2.0 * (1.0 + nu)), name="isotropic")


def isotropic_plane_stress(E: float, nu: float) -> np.ndarray:
    """The textbook isotropic plane-stress stiffness, for checking the orthotropic limit."""
    return E / (1 - nu**2) * np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])


@dataclass(frozen=True)
class Strengths:
    """Lamina strengths for the maximum-stress criterion, MPa (all positive)."""

    XT: float
    XC: float
    YT: float
    YC: float
    S12: float
