"""Exact solutions used to verify the EFG core."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TimoshenkoCantilever:
    """Plane-stress cantilever with a parabolic end shear (Timoshenko and Goodier).

    Domain [0, L] x [-D/2, D/2]; the end x = 0 is held at the exact displacements, the end x = L
    carries the shear traction of total P, top and bottom are free. Units are consistent but
    arbitrary (the classic benchmark: L = 48, D = 12, E = 3e7, nu = 0.3, P = 1000).
    """

    L: float = 48.0
    D: float = 12.0
    E: float = 3.0e7
    nu: float = 0.3
    P: float = 1000.0

    @property
    def inertia(self) -> float:
        return self.D**3 / 12.0

    def displacement(self, p: np.ndarray) -> np.ndarray:
        x, y = p[:, 0], p[:, 1]
        L, D, E, nu, P, I = self.L, self.D, self.E, self.nu, self.P, self.inertia
        ux = -P * y / (6 * E * I) * ((6 * L - 3 * x) * x + (2 + nu) * (y**2 - D**2 / 4))
        uy = P / (6 * E * I) * (3 * nu * y**2 * (L - x) + (4 + 5 * nu) * D**2 * x / 4 + (3 * L - x) * x**2)
        return np.column_stack([ux, uy])

    def stress(self, p: np.ndarray) -> np.ndarray:
        x, y = p[:, 0], p[:, 1]
        I = self.inertia
        sxx = -self.P * (self.L - x) * y / I
        txy = self.P / (2 * I) * (self.D**2 / 4 - y**2)
        return np.column_stack([sxx, np.zeros_like(x), txy])

    def strain(self, p: np.ndarray) -> np.ndarray:
        s = self.stress(p)
        E, nu = self.E, self.nu
        return np.column_stack([(s[:, 0] - nu * s[:, 1]) / E, (s[:, 1] - nu * s[:, 0]) / E, 2 * (1 + nu) / E * s[:, 2]])

    def traction(self, p: np.ndarray, normals: np.ndarray) -> np.ndarray:
        s = self.stress(p)
        nx, ny = normals[:, 0], normals[:, 1]
        return np.column_stack([s[:, 0] * nx + s[:, 2] * ny, s[:, 2] * nx + s[:, 1] * ny])


def linear_field(gradient: np.ndarray, offset: np.ndarray):
    """u(x) = offset + gradient @ x, as a callable of (n, 2) points, and its strain (3,)."""
    G, c = np.asarray(gradient, float), np.asarray(offset, float)

    def field(p: np.ndarray) -> np.ndarray:
        return c[None, :] + p @ G.T

    strain = np.array([G[0, 0], G[1, 1], G[0, 1] + G[1, 0]])
    return field, strain
