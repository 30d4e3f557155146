"""Materials: plane-stress orthotropic elasticity, rotation by fibre angle, strengths, failure, and
the named materials with their sources (`library`)."""

from .failure import (
    FIBRE_CLOSED,
    LONGITUDINAL,
    MATRIX_CLOSED,
    N_CLOSURE,
    PLANE_CLOSED,
    SEPARATION,
    SHEAR,
    TRANSVERSE,
    Degradation,
    closure_flags,
    max_stress_index,
    max_stress_modes,
    primary_index,
    unilateral_factors,
)
from .library import MATERIALS, UD_GFRP, UD_GFRP_STRENGTHS, MaterialData
from .orthotropic import (
    OrthotropicMaterial,
    RotatedMaterial,
    Strengths,
    isotropic,
    isotropic_plane_stress,
    rotate_stiffness,
    strain_rotation,
    stress_rotation,
)

__all__ = [
    "FIBRE_CLOSED",
    "LONGITUDINAL",
    "MATRIX_CLOSED",
    "N_CLOSURE",
    "PLANE_CLOSED",
    "SEPARATION",
    "SHEAR",
    "TRANSVERSE",
    "Degradation",
    "closure_flags",
    "max_stress_index",
    "max_stress_modes",
    "primary_index",
    "unilateral_factors",
    "MATERIALS",
    "MaterialData",
    "OrthotropicMaterial",
    "RotatedMaterial",
    "Strengths",
    "UD_GFRP",
    "UD_GFRP_STRENGTHS",
    "isotropic",
    "isotropic_plane_stress",
    "rotate_stiffness",
    "strain_rotation",
    "stress_rotation",
]
