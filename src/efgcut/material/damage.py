"""Initiation criteria per failure mode and energy-regularised (crack-band) damage evolution.

Every criterion here is written as a *failure index* r_k per mode k, r_k = 1 at initiation. For
maximum stress and Hashin it is homogeneous of degree one in the stress (r_k = 2 when the stress
is twice the initiating stress along the same path); for LaRC03 it is in all modes but fibre
compression, whose misalignment angle depends on the stress level (there r_k >= 1 still marks
failure exactly, but r_k is not a scale factor). A quadratic criterion F(sigma) = 1 becomes the factor by which the
stress must be scaled to reach it. This makes every criterion usable both for instant
degradation (fail where r >= 1) and for the damage law below, which is written in r.

Modes (columns of the index arrays), in material axes (1 along the fibres):

    FT fibre tension, FC fibre compression, MT matrix tension, MC matrix compression, S in-plane
    shear.

Criteria:

- "max-stress": each stress component against its strength (the secondary criterion of
  Kahwash, Shyha and Maheri, Composite Structures 2017, their eq. 22).
- "hashin": Hashin, "Failure criteria for unidirectional fiber composites", J. Applied
  Mechanics 47 (1980), plane stress: fibre tension (s11/XT)^2 + (t12/S12)^2, fibre compression
  (s11/XC)^2, matrix tension (s22/YT)^2 + (t12/S12)^2, matrix compression
  (s22/2ST)^2 + ((YC/2ST)^2 - 1) s22/YC + (t12/S12)^2; shear acts through the matrix modes
  (the S column is zero). ST, the transverse shear strength, is taken as YC/2 when not given
  (a fracture plane at 45 deg); with ST = YC/2 the matrix-compression form reduces to
  (s22/YC)^2 + (t12/S12)^2.
- "larc03": Davila, Camanho and Rose, "Failure criteria for FRP laminates", J. Composite
  Materials 39 (2005), in plane stress (see `_larc03`).

Damage law (Bazant and Oh, "Crack band theory for fracture of concrete", Materiaux et
Constructions 16, 1983; Lapczyk and Hurtado, "Progressive damage modeling in fiber-reinforced
materials", Composites Part A 38, 2007): linear softening of the equivalent stress against the
equivalent displacement delta = l_c * strain over a crack band of width l_c, so that a fully
damaged point has dissipated G_k per unit crack area whatever its size. With r the largest index
the point has seen, the damage is

    d = (1 - 1/r) / (1 - beta),   beta = l_c sigma0^2 / (2 G E),   0 <= d <= 1,

which reaches 1 at r = 1/beta; beta < 1 is required (else the band is too wide for the energy
and the law would snap back).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .library import UD_GFRP_DATA
from .orthotropic import Strengths

#: The paper's UD-GFRP (E1, E2, nu12, G12), MPa: LaRC03's moduli when none are given.
_PAPER_MODULI = (UD_GFRP_DATA.E1, UD_GFRP_DATA.E2, UD_GFRP_DATA.nu12, UD_GFRP_DATA.G12)

FT, FC, MT, MC, S = range(5)
N_MODES = 5
MODE_LABELS = ("fibre tension", "fibre compression", "matrix tension", "matrix compression", "in-plane shear")
CRITERIA = ("max-stress", "hashin", "larc03")


def _scale_to_quadratic(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """r such that F(sigma / r) = 1 for F(lambda sigma) = a lambda^2 + b lambda (a >= 0): the
    positive root lambda* of a l^2 + b l = 1 is 1 / r."""
    disc = np.sqrt(b * b + 4.0 * a)
    # 1 / lambda* = (b + disc) / 2, written without cancellation for b < 0
    return np.where(b >= 0, 0.5 * (b + disc), 2.0 * a / np.maximum(disc - b, np.finfo(float).tiny))


def failure_indices(
    sigma_material: np.ndarray,
    s: Strengths,
    criterion: str = "max-stress",
    transverse_shear_strength: float | None = None,
    larc_g: float = 1.0,
    larc_moduli: tuple[float, float, float, float] = _PAPER_MODULI,
) -> np.ndarray:
    """(n, 5) failure indices (FT, FC, MT, MC, S) of (n, 3) stresses in material axes (MPa).

    larc_g (G_Ic / G_IIc) and larc_moduli (E1, E2, nu12, G12 in MPa) are used by "larc03" only."""
    s11, s22, t12 = (np.asarray(sigma_material, float)[..., i] for i in range(3))
    r = np.zeros(s11.shape + (N_MODES,))
    tension1, tension2 = s11 >= 0, s22 >= 0
    if criterion == "max-stress":
        r[..., FT] = np.where(tension1, s11 / s.XT, 0.0)
        r[..., FC] = np.where(tension1, 0.0, -s11 / s.XC)
        r[..., MT] = np.where(tension2, s22 / s.YT, 0.0)
        r[..., MC] = np.where(tension2, 0.0, -s22 / s.YC)
        r[..., S] = np.abs(t12) / s.S12
        return r
    if criterion == "hashin":
        shear2 = (t12 / s.S12) ** 2
        r[..., FT] = np.where(tension1, np.sqrt((s11 / s.XT) ** 2 + shear2), 0.0)
        r[..., FC] = np.where(tension1, 0.0, -s11 / s.XC)
        r[..., MT] = np.where(tension2, np.sqrt((s22 / s.YT) ** 2 + shear2), 0.0)
        st = 0.5 * s.YC if transverse_shear_strength is None else transverse_shear_strength
        a = (s22 / (2.0 * st)) ** 2 + shear2
        b = ((s.YC / (2.0 * st)) ** 2 - 1.0) * s22 / s.YC
        r[..., MC] = np.where(tension2, 0.0, _scale_to_quadratic(a, b))
        return r
    if criterion == "larc03":
        return _larc03(
            s11,
            s22,
            t12,
            s,
            r,
            g=larc_g,
            E1=larc_moduli[0],
            E2=larc_moduli[1],
            nu12=larc_moduli[2],
            G12=larc_moduli[3],
        )
    raise ValueError(f"unknown failure criterion {criterion!r}; use one of {CRITERIA}")


#: LaRC03 fracture angle of pure transverse compression (Davila, Camanho and Rose 2005), deg.
LARC_ALPHA0_DEG = 53.0
_ALPHAS = np.deg2rad(np.linspace(0.0, 90.0, 181))


def _larc03(
    s11, s22, t12, s: Strengths, r: np.ndarray, g: float, E1: float, E2: float, nu12: float, G12: float
) -> np.ndarray:
    """LaRC03 in plane stress (Davila, Camanho and Rose, "Failure criteria for FRP laminates",
    J. Composite Materials 39, 2005), with the unidirectional strengths as in-situ strengths (a
    thick unidirectional block, not a ply embedded in a laminate). g = G_Ic / G_IIc.

    Modes: fibre tension (their criterion #3), fibre compression (#4 / #5 in the frame of the
    fibre misalignment), matrix tension (#1), matrix compression (#2, the fracture-plane angle
    searched over 0..90 deg in 0.5 deg steps); the shear column is zero (shear acts through the
    matrix modes). #6 (matrix compression under high fibre compression) is not used."""
    a0 = np.deg2rad(LARC_ALPHA0_DEG)
    eta_t = -1.0 / np.tan(2 * a0)
    s_t = s.YC * np.cos(a0) * (np.sin(a0) + np.cos(a0) / np.tan(2 * a0))
    s_l = s.S12
    eta_l = -s_l * np.cos(2 * a0) / (s.YC * np.cos(a0) ** 2)
    shear = np.abs(t12)
    # matrix tension (#1): (1 - g) s22/YT + g (s22/YT)^2 + (t12/SL)^2 = 1
    a = g * (s22 / s.YT) ** 2 + (t12 / s_l) ** 2
    b = (1.0 - g) * s22 / s.YT
    r[..., MT] = np.where(s22 >= 0, _scale_to_quadratic(a, b), 0.0)
    # matrix compression (#2): quadratic in the effective shear tractions of the fracture plane
    ca, sa = np.cos(_ALPHAS), np.sin(_ALPHAS)
    tt = np.maximum(-s22[..., None] * ca * (sa - eta_t * ca), 0.0)
    tl = np.maximum(ca * (shear[..., None] + eta_l * s22[..., None] * ca), 0.0)
    fi_mc = ((tt / s_t) ** 2 + (tl / s_l) ** 2).max(axis=-1)
    r[..., MC] = np.where(s22 < 0, np.sqrt(fi_mc), 0.0)
    # fibre tension (#3): the fibre strain against its failure strain
    r[..., FT] = np.where(s11 >= 0, np.maximum((s11 - nu12 * s22) / s.XT, 0.0), 0.0)
    # fibre compression (#4, #5): stresses in the frame of the misaligned fibres
    q = s_l / s.XC + eta_l
    phi_c = np.arctan((1.0 - np.sqrt(1.0 - 4.0 * q * (s_l / s.XC))) / (2.0 * q))
    phi = (shear + (G12 - s.XC) * phi_c) / (G12 + s11 - s22)
    c, sn = np.cos(phi), np.sin(phi)
    s22m = sn**2 * s11 + c**2 * s22 - 2 * sn * c * shear
    t12m = -sn * c * s11 + sn * c * s22 + (c**2 - sn**2) * shear
    kink = np.maximum(np.abs(t12m) + eta_l * s22m, 0.0) / s_l
    am = g * (s22m / s.YT) ** 2 + (t12m / s_l) ** 2
    bm = (1.0 - g) * s22m / s.YT
    split = _scale_to_quadratic(am, bm)
    r[..., FC] = np.where(s11 < 0, np.where(s22m < 0, kink, split), 0.0)
    return r


def softening_beta(
    band_length_mm: np.ndarray, strength: np.ndarray, modulus: np.ndarray, fracture_energy: np.ndarray
) -> np.ndarray:
    """beta = l_c sigma0^2 / (2 G E): the ratio of the equivalent displacement at initiation to
    the one at full damage (dimensionless; lengths mm, stresses MPa, energies N/mm)."""
    return band_length_mm * np.asarray(strength) ** 2 / (2.0 * np.asarray(fracture_energy) * np.asarray(modulus))


def damage_from_index(r_max: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """Linear-softening damage of the largest index seen, r_max, for a band with ratio beta (< 1)."""
    r = np.maximum(r_max, 1.0)
    return np.clip((1.0 - 1.0 / r) / (1.0 - beta), 0.0, 1.0)


def dissipated_energy_density(d: np.ndarray, beta: np.ndarray, strength: np.ndarray, modulus: np.ndarray) -> np.ndarray:
    """Energy per unit volume (N/mm^2 = MJ/m^3) dissipated by a point on the linear-softening law
    when its damage has grown from 0 to d: the area between the elastic line and the softening
    curve up to the current equivalent strain. At d = 1 it is G / l_c."""
    e0 = np.asarray(strength) / np.asarray(modulus)  # initiation strain
    # equivalent strain where the damage is d: r = 1 / (1 - d (1 - beta))
    r = 1.0 / (1.0 - np.asarray(d) * (1.0 - beta))
    ef = e0 / beta
    e = r * e0
    sigma = np.asarray(strength) * (ef - e) / (ef - e0)  # on the softening branch
    # area under the curve up to e minus the elastic energy still stored at (e, sigma)
    area = 0.5 * strength * e0 + 0.5 * (strength + sigma) * (e - e0)
    return np.where(np.asarray(d) > 0, area - 0.5 * sigma * e, 0.0)


@dataclass(frozen=True)
class Criterion:
    """A failure criterion with what it needs beyond the strengths: its name (one of CRITERIA),
    and for LaRC03 the ratio g = G_Ic / G_IIc and the lamina moduli."""

    name: str = "max-stress"
    g: float = 1.0
    moduli: tuple[float, float, float, float] = _PAPER_MODULI

    def indices(self, sigma_material: np.ndarray, strengths: Strengths) -> np.ndarray:
        """(n, 5) failure indices, see failure_indices."""
        return failure_indices(sigma_material, strengths, self.name, larc_g=self.g, larc_moduli=self.moduli)
