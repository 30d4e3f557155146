"""Penalty frictional contact with a rigid body."""

from .penalty import OPEN, SLIP, STICK, ContactLaw, ContactResponse, contact_response, tangent_blocks

__all__ = ["OPEN", "SLIP", "STICK", "ContactLaw", "ContactResponse", "contact_response", "tangent_blocks"]
