"""What the stepper (`efgcut.cutting.simulation`) needs of a failure model."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ...assembly import Region
from .state import DamageState


class FailureModel(Protocol):
    """A failure model owns everything about material failure in a run: the initiation criteria,
    how its state evolves from a converged displacement field, the degraded stiffness of each
    integration point, and what "broken" means for chip completion."""

    name: str

    def initial_state(self) -> DamageState: ...

    def evaluate(self, u: np.ndarray, advance: float, state: DamageState) -> DamageState:
        """The state after checking the criteria on the converged displacement u at this advance."""
        ...

    def changed(self, old: DamageState, new: DamageState) -> bool:
        """Whether new needs another equilibrium and check (stiffness or criteria changed)."""
        ...

    def changed_points(self, old: DamageState, new: DamageState) -> np.ndarray:
        """Integration points whose stiffness differs between the two states."""
        ...

    def point_stiffness(self, state: DamageState, points: np.ndarray | None = None) -> np.ndarray:
        """(n, 3, 3) degraded stiffness in x-y axes at the points (all by default)."""
        ...

    def chip_complete(self, state: DamageState, advance: float) -> bool: ...

    def broken(self, state: DamageState) -> np.ndarray:
        """(n_ip,) the points a chip's failure path runs through (removed and settled included)."""
        ...

    def rebuilt(self, region: Region) -> FailureModel:
        """The same model on a region whose removed points carry no weight (after a chip)."""
        ...

    def counts(self, state: DamageState) -> dict[str, int]:
        """Failed points per mode, for the history (keys of MODE_COLUMNS plus failed_plane)."""
        ...

    def damage_fields(self, state: DamageState) -> dict[str, np.ndarray]:
        """The model's damage variables as (n_ip,) fields by mode label (`material.damage.
        MODE_LABELS`), 0..1, for output; empty for a model without damage variables."""
        ...
