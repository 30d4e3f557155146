"""Materials: plane-stress orthotropic elasticity, rotation by fibre angle, strengths."""

from .orthotropic import (UD_GFRP, UD_GFRP_STRENGTHS, OrthotropicMaterial, RotatedMaterial, Strengths, isotropic,
                          isotropic_plane_stress, rotate_stiffness, strain_rotation, stress_rotation)

__all__ = [
    "OrthotropicMaterial", "RotatedMaterial", "Strengths", "UD_GFRP", "UD_GFRP_STRENGTHS", "isotropic",
    "isotropic_plane_stress", "rotate_stiffness", "strain_rotation", "stress_rotation",
]
