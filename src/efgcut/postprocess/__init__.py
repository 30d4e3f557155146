"""Post-processing: fields at points from the nodal parameters."""

from .recovery import FieldRecovery, FieldValues, displacements, nodal_displacements, recover

__all__ = ["FieldRecovery", "FieldValues", "displacements", "nodal_displacements", "recover"]
