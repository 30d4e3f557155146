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


def max_stress_index(sigma_material: np.ndarray, s: Strengths) -> np.ndarray:
    """(n,) the largest stress over its strength of eq. (22) (1 where a point initiates failure)."""
    s11, s22, t12 = sigma_material[..., 0], sigma_material[..., 1], sigma_material[..., 2]
    fibre = np.abs(s11) / np.where(s11 >= 0, s.XT, s.XC)
    matrix = np.abs(s22) / np.where(s22 >= 0, s.YT, s.YC)
    return np.maximum(np.maximum(fibre, matrix), np.abs(t12) / s.S12)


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

    def unilateral(self, modes: np.ndarray, closure: np.ndarray, shear_share: float) -> np.ndarray:
        """(n, 3) factors of (n,) mode flags under unilateral degradation (`unilateral_factors`)
        with (n,) closure bits: the fibre mode cracks across the fibres, the transverse and shear
        modes along them, the separation along the cutting plane. With every crack open (closure
        0) this is `factors` exactly."""
        rows = np.array([self.longitudinal, self.transverse, self.shear, self.longitudinal], float)
        damage = _flag_damage(modes).astype(float)
        return unilateral_factors(rows, damage, _FLAG_CRACKS, closure, shear_share)


# --- unilateral degradation (crack closure), docs/model.md sec. 5.3 -------------------------
#: Closure bits of a damaged point: the strain across each crack family is compressive.
FIBRE_CLOSED, MATRIX_CLOSED, PLANE_CLOSED = 1, 2, 4
N_CLOSURE = 8  # combinations of the three bits
ALL_FAMILIES = FIBRE_CLOSED | MATRIX_CLOSED | PLANE_CLOSED


#: The instant model's mode flags, and the crack family each one's failure opens: the fibre mode
#: cracks across the fibres, the transverse and shear modes along them, the separation along the
#: cutting plane (`Degradation.unilateral`, `crack_families`).
_FLAGS = np.array([LONGITUDINAL, TRANSVERSE, SHEAR, SEPARATION])
_FLAG_CRACKS = np.array([FIBRE_CLOSED, MATRIX_CLOSED, MATRIX_CLOSED, PLANE_CLOSED])


def _flag_damage(modes: np.ndarray) -> np.ndarray:
    """(n, 4) bool: which of _FLAGS each of (n,) mode flags has."""
    return (np.asarray(modes)[:, None] & _FLAGS[None]) > 0


def families_of(damaged: np.ndarray, cracks: np.ndarray) -> np.ndarray:
    """(n,) the closure bits of the crack families of the damaged modes: damaged (n, m) bool,
    cracks (m,) each mode's crack family bit (0 for a mode that degrades symmetrically)."""
    return np.bitwise_or.reduce(np.where(damaged, np.asarray(cracks)[None, :], 0), axis=1).astype(np.int64)


def crack_families(modes: np.ndarray) -> np.ndarray:
    """(n,) the closure bits of the crack families (n,) mode flags have: a fibre crack for
    longitudinal failure, a matrix crack for transverse or shear failure, the separated cutting
    plane for separation (those `Degradation.unilateral` degrades by). Only these bits can change
    a point's stiffness; the others stay 0."""
    return families_of(_flag_damage(modes), _FLAG_CRACKS)


def closure_flags(
    eps_material: np.ndarray,
    eps_yy: np.ndarray,
    previous: np.ndarray,
    fresh: np.ndarray,
    band: np.ndarray,
    held: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """(n,) closure bits from the strains: eps_material (n, 3) in material axes (11, 22, 12),
    eps_yy (n,) across the cutting plane. A crack family is closed while the normal strain across
    it (eps_11 for a fibre crack, eps_22 for a matrix crack, eps_yy for the separated cutting
    plane) is compressive. With hysteresis: a closed crack opens only above +band, an open one
    closes only below -band (band (3,) strains for the three families); fresh (n,) points, newly
    damaged, take the plain sign (fresh (n, 3): per family, for a point whose family is new).
    held: (material, yy) strains that decide whether a closed crack opens, in place of the strains
    themselves (the continuous closure law's stress measure)."""
    strain = np.stack([eps_material[:, 0], eps_material[:, 1], eps_yy], axis=1)
    opens = strain if held is None else np.stack([held[0][:, 0], held[0][:, 1], held[1]], axis=1)
    bits = np.array([FIBRE_CLOSED, MATRIX_CLOSED, PLANE_CLOSED])
    was = (np.asarray(previous)[:, None] & bits) > 0
    fresh = np.asarray(fresh, bool)
    fresh = fresh[:, None] if fresh.ndim == 1 else fresh
    band = np.where(fresh, 0.0, np.asarray(band, float)[None, :])
    closed = np.where(was, opens <= band, strain < -band)
    return (closed * bits).sum(axis=1).astype(np.int64)


def unilateral_factors(
    rows: np.ndarray, damage: np.ndarray, cracks: np.ndarray, closure: np.ndarray, shear_share: float
) -> np.ndarray:
    """(n, 3) stiffness factors on (E1, E2, G12) under unilateral degradation.

    rows (m, 3): each mode's factors at full damage (Table 2 rows); damage (n, m), 0..1; cracks
    (m,): the closure bit of each mode's crack family, 0 for a mode that degrades symmetrically;
    closure (n,): the points' closure bits. Mode k at damage d degrades property j to
    1 - d (1 - rows[k, j]) (the symmetric law) while its crack is open; while it is closed the
    mode leaves E1 and E2 intact and G12 at no less than 1 - d (1 - shear_share). The point's
    factor is the smallest over its modes, so with every crack open this is the symmetric law
    exactly."""
    rows = np.asarray(rows, float)
    d = np.asarray(damage, float)[:, :, None]
    # at full damage the row itself (not 1 - (1 - f), which rounds)
    g = np.where(d >= 1.0, rows[None], 1.0 - d * (1.0 - rows[None]))  # (n, m, 3)
    cracks = np.asarray(cracks)[None, :]
    closed = (cracks > 0) & ((np.asarray(closure)[:, None] & cracks) > 0)  # (n, m)
    share = np.where(d[..., 0] >= 1.0, shear_share, 1.0 - d[..., 0] * (1.0 - shear_share))
    g[..., 0] = np.where(closed, 1.0, g[..., 0])
    g[..., 1] = np.where(closed, 1.0, g[..., 1])
    g[..., 2] = np.where(closed, np.maximum(g[..., 2], share), g[..., 2])
    return g.min(axis=1) if g.shape[1] else np.ones((g.shape[0], 3))
