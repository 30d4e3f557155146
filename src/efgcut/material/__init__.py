"""Materials: plane-stress orthotropic elasticity, rotation by fibre angle, strengths, failure."""

from .failure import (
    LONGITUDINAL,
    SEPARATION,
    SHEAR,
    TRANSVERSE,
    Degradation,
    max_stress_modes,
    primary_index,
)
from .orthotropic import (
    UD_GFRP,
    UD_GFRP_STRENGTHS,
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
    "LONGITUDINAL",
    "SEPARATION",
    "SHEAR",
    "TRANSVERSE",
    "Degradation",
    "max_stress_modes",
    "primary_index",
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
