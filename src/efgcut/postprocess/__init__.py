"""Post-processing: fields at points from the nodal parameters."""

from .recovery import FieldValues, displacements, nodal_displacements, recover

__all__ = ["FieldValues", "displacements", "nodal_displacements", "recover"]
