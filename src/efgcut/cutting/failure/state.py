"""The failure state of a run, one type per failure model, and the chip-removal masks both carry.

The stepper never looks inside a state; the failure model that made it does. What every state
has: `modes` (the failure-mode flags the history counts and the figures show) and `chips` (which
points have left with a removed chip, which broken points a chip left behind).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ...material import LONGITUDINAL, SHEAR, TRANSVERSE
from .closure import ClosureState

#: Failure-mode columns of the history, in order.
MODE_COLUMNS = {
    "failed_longitudinal": LONGITUDINAL,
    "failed_transverse": TRANSVERSE,
    "failed_shear": SHEAR,
}


@dataclass(frozen=True)
class ChipMasks:
    """What the removed chips (`efgcut.cutting.chips`) changed: (n_ip,) the points that have left
    the model, and the broken points that an earlier chip's failure left behind on the new
    surfaces, which the next chip's test does not count (None before the first removal)."""

    removed: np.ndarray | None = None
    settled: np.ndarray | None = None

    def frozen(self, old: np.ndarray, new: np.ndarray) -> np.ndarray:
        """new (n_ip, ...) with the removed points' rows kept as in old: what has left the model no
        longer fails."""
        if self.removed is None:
            return new
        return np.where(self.removed.reshape(-1, *([1] * (new.ndim - 1))), old, new)

    def counted(self, broken: np.ndarray) -> np.ndarray:
        """broken (n_ip,) without the removed and the settled points: what the chip test counts."""
        out = broken
        for mask in (self.removed, self.settled):
            if mask is not None:
                out = out & ~mask
        return out


class _WithChips:
    """The chip masks' fields read on the state itself (for the figures and ParaView files)."""

    chips: ChipMasks

    @property
    def removed(self) -> np.ndarray | None:
        return self.chips.removed

    @property
    def settled(self) -> np.ndarray | None:
        return self.chips.settled


@dataclass(frozen=True)
class InstantState(_WithChips):
    """The state of the instant-degradation model after a converged increment.

    modes: (n_ip,) bit flags of the failure modes each point has (LONGITUDINAL, TRANSVERSE,
    SHEAR, SEPARATION). plane_failed: (n_plane,) the primary criterion met at the cutting-plane
    points. onset: chip formation has begun (the secondary criterion is active). closure: the
    closure bits of the damaged points under unilateral degradation (`closure.py`), None under
    the symmetric law."""

    modes: np.ndarray
    plane_failed: np.ndarray
    onset: bool
    chips: ChipMasks = field(default_factory=ChipMasks)
    closure: ClosureState | None = None


@dataclass(frozen=True)
class ProgressiveState(_WithChips):
    """The state of the progressive (crack-band) model after a converged increment.

    index: (n_zone, 5) the largest failure index each chip-zone point has seen per mode (FT, FC,
    MT, MC, S); damage: (n_zone, 5) the damage its stiffness carries, 0..1; modes: (n_ip,) the
    flags of the modes fully damaged at each point; closure: as for `InstantState`."""

    modes: np.ndarray
    index: np.ndarray
    damage: np.ndarray
    chips: ChipMasks = field(default_factory=ChipMasks)
    closure: ClosureState | None = None
    #: no cutting-plane criterion: nothing fails on the plane as such
    plane_failed = np.zeros(0, bool)


#: The state of any failure model (for annotations).
DamageState = InstantState | ProgressiveState


def closure_changed(old: DamageState, new: DamageState) -> np.ndarray:
    """(n_ip,) the points whose closure bits differ between the states (none under the
    symmetric law)."""
    if new.closure is None:
        return np.zeros(len(new.modes), bool)
    if old.closure is None:
        return new.closure.bits != 0
    return new.closure.bits != old.closure.bits


def closure_offsets(damage: DamageState | None) -> ClosureState | None:
    """The closure state of `damage` if it carries the continuous closure law's offsets, else
    None (symmetric or secant law, or no state)."""
    closure = None if damage is None else damage.closure
    return None if closure is None or closure.stress is None else closure


def closings_only(failure, old: DamageState, new: DamageState) -> bool:
    """Whether the change from old to new only closes cracks of points whose cracks were all open,
    under the continuous closure law (no failure changed, nothing else switched): a change that
    keeps every point's stress at the displacement it was found at, so that the state stays in
    equilibrium (closure.py; a second closure or an opening changes the stress)."""
    c_old, c_new = old.closure, closure_offsets(new)
    if c_new is None or c_old is None:
        return False
    if failure.changed_points(old, replace(new, closure=c_old)).size:
        return False
    return not np.any(c_old.bits[c_new.bits != c_old.bits])


def failure_counts(state: DamageState) -> dict[str, int]:
    """Failed points per mode and failed cutting-plane points: the history's failure columns."""
    out = {name: int(((state.modes & flag) > 0).sum()) for name, flag in MODE_COLUMNS.items()}
    out["failed_plane"] = int(state.plane_failed.sum())
    return out
