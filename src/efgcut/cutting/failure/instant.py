"""The paper's dual failure scheme with instant degradation, on a local or an averaged stress.

Kahwash, Shyha and Maheri (Composite Structures, 2017): the primary criterion on the cutting
plane ahead of the tool tip (their eq. 21, strengths of their Table 1) and, once two neighbouring
cutting-plane points have failed, the secondary criterion (eq. 22, maximum stress, or another
criterion of `efgcut.material.damage`) at every integration point, with instant stiffness
degradation by the factors of their Table 2.

Which stress the criteria read is a strategy, the *sampler*:

- `LocalStress` (failure_model = "seed", the paper): the stress at each point, the secondary
  criterion with the stiffness of the state being checked;
- `AveragedStress` (failure_model = "nonlocal"): the effective stresses (those of the intact
  material at the current strains: the strain drives failure, as in nonlocal damage mechanics,
  Pijaudier-Cabot and Bazant, J. Engineering Mechanics 113, 1987) averaged with a Gaussian weight
  over failure_length, in the chip zone. The average of a stress singular at the tool tip is
  finite and tends to a limit as the cloud is refined, so failure no longer starts at a load that
  vanishes with the node spacing. The averaging goes through a regular auxiliary grid
  (`GriddedAverage`), so its memory grows linearly with the cloud.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import Protocol

import numpy as np

from ...assembly import Region, strains, stresses
from ...discretisation.neighbourhood import GriddedAverage
from ...material import (
    LONGITUDINAL,
    N_CLOSURE,
    SEPARATION,
    SHEAR,
    TRANSVERSE,
    Degradation,
    RotatedMaterial,
    Strengths,
    crack_families,
    max_stress_index,
    max_stress_modes,
    primary_index,
)
from ...material.damage import Criterion
from .closure import ClosureState, CrackClosure
from .state import InstantState, closure_changed, failure_counts
from .zone import CuttingZone

DEFAULT_CRITERION = Criterion()


class StrainField:
    """One displacement field u as a failure check reads it: its strains at the integration
    points, and whatever a sampler derives from them (`derived`), each computed once. A check
    reads the strains up to three times (the cutting plane, the integration points, the crack
    closure); the averaged sampler's plane and point values share one pass over its grid."""

    def __init__(self, region: Region, u: np.ndarray):
        self.region, self.u = region, u
        self._derived: dict = {}

    @cached_property
    def strains(self) -> np.ndarray:
        """(n_ip, 3) engineering strains of u."""
        return strains(self.region, self.u)

    def derived(self, key, compute):
        """compute() the first time key is asked for, the stored value after that."""
        if key not in self._derived:
            self._derived[key] = compute()
        return self._derived[key]


class StressSampler(Protocol):
    """Which stresses the instant model's criteria read (x-y axes), of a `StrainField`."""

    name: str

    def plane_stress(self, field: StrainField) -> np.ndarray:
        """(n_plane, 3) at the cutting-plane points, for the primary criterion."""
        ...

    def point_stress(self, field: StrainField, stiffness: np.ndarray) -> np.ndarray:
        """(n_ip, 3) at the integration points, for the secondary criterion; stiffness: (n_ip, 3, 3)
        that of the state being checked."""
        ...

    def rebuilt(self, region: Region) -> StressSampler:
        """The same sampler on a region whose removed points carry no weight."""
        ...


@dataclass(frozen=True)
class LocalStress:
    """The stress at each point (the paper): intact stiffness on the cutting plane, the checked
    state's stiffness at the integration points."""

    region: Region
    zone: CuttingZone
    D_intact: np.ndarray
    name: str = "seed"

    def plane_stress(self, field: StrainField) -> np.ndarray:
        return (self.D_intact @ (self.zone.plane_strain @ field.u).reshape(-1, 3).T).T

    def point_stress(self, field: StrainField, stiffness: np.ndarray) -> np.ndarray:
        return stresses(stiffness, field.strains)

    def rebuilt(self, region: Region) -> LocalStress:
        return replace(self, region=region)


@dataclass(frozen=True)
class AveragedStress:
    """Effective stresses averaged over `length` (mm) in the chip zone, local ones elsewhere (see
    the module docstring). Build it with `AveragedStress.build`."""

    region: Region
    zone: CuttingZone
    D_intact: np.ndarray
    length: float
    points: GriddedAverage  # the averages at the chip zone's integration points
    plane: GriddedAverage  # ... and at the cutting-plane points
    name: str = "nonlocal"

    @classmethod
    def build(cls, region: Region, zone: CuttingZone, D_intact: np.ndarray, length: float) -> AveragedStress:
        ip, w = region.points, region.weights
        # the averages reach 2 lengths beyond the zone that can fail, and no further
        inside = ip[zone.chip_zone]
        reach = 2.0 * length
        box = (
            inside[:, 0].min() - reach,
            inside[:, 0].max() + reach,
            inside[:, 1].min() - reach,
            min(inside[:, 1].max() + reach, ip[:, 1].max()),
        )
        points = GriddedAverage.build(inside, ip, w, length, box)
        plane = points.retargeted(zone.plane_points)
        return cls(region, zone, D_intact, length, points, plane)

    def _effective(self, field: StrainField) -> np.ndarray:
        """(n_ip, 3) stresses of the intact material at the current strains."""
        return field.derived((id(self), "effective"), lambda: stresses(self.D_intact, field.strains))

    def _grid(self, field: StrainField) -> np.ndarray:
        """The effective stresses averaged on the grid that the plane's and the points' averages
        share (`build` gives both the same box and length)."""
        return field.derived((id(self), "grid"), lambda: self.points.grid_values(self._effective(field)))

    def plane_stress(self, field: StrainField) -> np.ndarray:
        return self.plane.interpolate @ self._grid(field)

    def point_stress(self, field: StrainField, stiffness: np.ndarray) -> np.ndarray:
        out = self._effective(field).copy()
        out[self.zone.chip_zone] = self.points.interpolate @ self._grid(field)
        return out

    def rebuilt(self, region: Region) -> AveragedStress:
        # the averages are rebuilt with the new weights: removed points drop out of them
        return AveragedStress.build(region, self.zone, self.D_intact, self.length)


@dataclass(frozen=True)
class InstantFailure:
    """The dual scheme with instant degradation (see the module docstring), reading the stresses
    of `sampler`. Build it with `instant_failure`."""

    region: Region
    material: RotatedMaterial
    strengths: Strengths
    degradation: Degradation
    normal_strength: float  # F_n on the cutting plane at this fibre angle, MPa
    shear_strength: float  # F_s, MPa
    zone: CuttingZone
    sampler: StressSampler
    # (16, 3, 3) the stiffness of every combination of mode flags; (16 x 8, 3, 3) with `closure`,
    # row 8 modes + closure bits
    stiffness_table: np.ndarray
    criterion: Criterion = DEFAULT_CRITERION
    closure: CrackClosure | None = None  # None: symmetric degradation (the paper)
    # the secondary criterion checks every point from the first increment on, not only once the
    # cutting plane has failed (the paper)
    secondary_from_start: bool = False
    # of the points one check finds newly failing, only those whose index is at least this
    # fraction of the largest fail before the next re-equilibration (None: all of them, the paper)
    event_ratio: float | None = None
    # the secondary criterion fails only points next to the tool tip or next to failure linked to
    # it (`growth_front`); False: any point over its strength (the paper)
    tracked: bool = False

    @property
    def name(self) -> str:
        return self.sampler.name

    def initial_state(self) -> InstantState:
        return InstantState(
            modes=np.zeros(self.region.n_points, np.int64),
            plane_failed=np.zeros(len(self.zone.plane_points), bool),
            onset=self.secondary_from_start,
            closure=None if self.closure is None else self.closure.initial(self.region.n_points),
        )

    def _table_rows(self, modes: np.ndarray, closure: ClosureState | None) -> np.ndarray:
        return modes if self.closure is None or closure is None else modes * N_CLOSURE + closure.bits

    def point_stiffness(self, state: InstantState, points: np.ndarray | None = None) -> np.ndarray:
        rows = self._table_rows(state.modes, state.closure)
        return self.stiffness_table[rows if points is None else rows[points]]

    def evaluate(self, u: np.ndarray, advance: float, state: InstantState) -> InstantState:
        modes = state.modes.copy()
        plane_failed = state.plane_failed.copy()
        onset = state.onset
        zone = self.zone
        field = StrainField(self.region, u)
        # primary criterion (eq. 21) at the cutting-plane points ahead of the tip
        fp = primary_index(self.sampler.plane_stress(field), self.normal_strength, self.shear_strength)
        ahead = zone.plane_points[:, 0] > zone.x_tip + advance - 1e-12
        newly = ahead & ~plane_failed & (fp >= 1.0)
        if newly.any():
            plane_failed |= newly
            band = zone.plane_band
            modes[(band >= 0) & newly[np.maximum(band, 0)]] |= SEPARATION
        if not onset:
            onset = bool(np.any(plane_failed[1:] & plane_failed[:-1]))
        if onset:
            # secondary criterion (eq. 22) in material axes at every integration point (the local
            # sampler with the stiffness of the state being checked, separation included)
            sig = self.sampler.point_stress(field, self.stiffness_table[self._table_rows(modes, state.closure)])
            found, index = self._secondary(self.material.to_material_axes(sig))
            if state.chips.removed is not None:
                # what has left with a chip no longer fails, nor sets the scale of the events
                found = np.where(state.chips.removed, 0, found)
            if self.tracked:
                found = np.where(self.growth_front(modes, advance, state.chips.removed), found, 0)
            modes |= self._events(modes, found, index)
        modes = state.chips.frozen(state.modes, modes)
        closure = None
        if self.closure is not None:
            eps = field.strains
            removed = state.chips.removed
            held = self.closure.held_strains(eps, state.closure)
            families = (crack_families(state.modes), crack_families(modes))
            was, now = state.modes != 0, modes != 0
            closure = self.closure.update(eps, state.closure, was, now, advance, removed, held, families)
            table = self.stiffness_table

            def stiffness_of(bits: np.ndarray, points: np.ndarray) -> np.ndarray:
                return table[modes[points] * N_CLOSURE + bits]

            failed = modes != state.modes
            closure = self.closure.carried(state.closure, closure, eps, was, failed, stiffness_of)
        return replace(state, modes=modes, plane_failed=plane_failed, onset=onset, closure=closure)

    def _secondary(self, sigma_material: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mode flags the secondary criterion finds violated, and each point's failure index (the
        largest of its modes, 1 at initiation): the paper's eq. 22 exactly, or the modes of another
        criterion whose index is at or above 1 (see `classified_modes`)."""
        if self.criterion.name == "max-stress":
            return max_stress_modes(sigma_material, self.strengths), max_stress_index(sigma_material, self.strengths)
        indices = self.criterion.indices(sigma_material, self.strengths)
        return classified_modes(indices >= 1.0, sigma_material, self.strengths), indices.max(axis=1)

    def _events(self, modes: np.ndarray, found: np.ndarray, index: np.ndarray) -> np.ndarray:
        """The found modes that fail in this check: all (the paper), or with `event_ratio` those
        of the points whose index is within that fraction of the most critical newly failing point,
        so that the others see the stresses the first failures leave before they are checked again
        (sequentially linear, event-by-event analysis: Rots, Belletti and Invernizzi, Engineering
        Fracture Mechanics 2008)."""
        if self.event_ratio is None:
            return found
        gaining = (found & ~modes) != 0
        if not gaining.any():
            return found
        worst = float(index[gaining].max())
        return np.where(gaining & (index < self.event_ratio * worst), 0, found)

    def growth_front(self, modes: np.ndarray, advance: float, removed: np.ndarray | None) -> np.ndarray:
        """(n_ip,) where the secondary criterion may fail a point under tracked growth: within the
        tool tip's neighbourhood, or next to (one step on the chip zone's graph from) failed
        material linked to the tip through failed material. A crack grows from the tool one ring
        of points per check, so no check breaks material far ahead of it however far the stress
        exceeds the strengths there (crack tracking: Cervera, Pela, Clemente and Roca, Engineering
        Fracture Mechanics 2010)."""
        zone = self.zone
        near = zone.near_tip(self.region.points, advance)
        failed = modes != 0
        if removed is not None:
            near = near & ~removed
            failed = failed & ~removed
        labels = zone.graph.components(failed | near)
        linked = np.isin(labels, np.unique(labels[near])) & failed
        return near | (zone.graph.adjacency @ linked.astype(np.int8) > 0)

    def changed(self, old: InstantState, new: InstantState) -> bool:
        return new.onset != old.onset or bool(np.any(new.modes != old.modes)) or bool(closure_changed(old, new).any())

    def changed_points(self, old: InstantState, new: InstantState) -> np.ndarray:
        return np.flatnonzero((new.modes != old.modes) | closure_changed(old, new))

    def broken(self, state: InstantState) -> np.ndarray:
        return (state.modes & (LONGITUDINAL | SHEAR | SEPARATION)) > 0

    def chip_complete(self, state: InstantState, advance: float) -> bool:
        """Longitudinal or shear failure (with the separated cutting plane) links the cutting
        zone at the tool tip to the free surface y = H (after a chip: failure that the earlier
        chips did not leave behind)."""
        if not state.onset:
            return False
        zone = self.zone
        failed = state.chips.counted(self.broken(state))
        if not failed[zone.top_points].any():
            return False
        sources = zone.near_tip(self.region.points, advance) | (failed & ((state.modes & SEPARATION) > 0))
        return zone.graph.connects(failed, sources, zone.top_points)

    def rebuilt(self, region: Region) -> InstantFailure:
        return replace(self, region=region, sampler=self.sampler.rebuilt(region))

    def counts(self, state: InstantState) -> dict[str, int]:
        return failure_counts(state)

    def damage_fields(self, state: InstantState) -> dict[str, np.ndarray]:
        return {}


def instant_failure(
    region: Region,
    material: RotatedMaterial,
    strengths: Strengths,
    degradation: Degradation,
    plane_strengths: tuple[float, float],
    zone: CuttingZone,
    sampler: StressSampler,
    criterion: Criterion = DEFAULT_CRITERION,
    closure: CrackClosure | None = None,
    secondary_from_start: bool = False,
    event_ratio: float | None = None,
    tracked: bool = False,
) -> InstantFailure:
    """The instant model; plane_strengths: (F_n, F_s) on the cutting plane, MPa; closure: the
    crack closure of unilateral degradation (None: the paper's symmetric degradation);
    secondary_from_start: the secondary criterion is active from the first increment; event_ratio:
    see `InstantFailure._events`; tracked: see `InstantFailure.growth_front`."""
    # the stiffness of all 16 flag combinations (x 8 closure bits): a look-up costs less than
    # rotating per point
    modes = np.arange(2 * SEPARATION)
    if closure is None:
        table = material.stiffness(degradation.factors(modes))
    else:
        m, c = np.repeat(modes, N_CLOSURE), np.tile(np.arange(N_CLOSURE), len(modes))
        table = material.stiffness(degradation.unilateral(m, c, closure.shear_share))
    F_n, F_s = plane_strengths
    return InstantFailure(
        region,
        material,
        strengths,
        degradation,
        F_n,
        F_s,
        zone,
        sampler,
        table,
        criterion,
        closure,
        secondary_from_start,
        event_ratio,
        tracked,
    )


def classified_modes(failed: np.ndarray, sigma_material: np.ndarray, s: Strengths) -> np.ndarray:
    """(n,) mode flags of (n, 5) failed criterion modes (FT, FC, MT, MC, S), each classified by the
    stress over its strength that dominates it.

    Hashin and LaRC03 have no shear mode of their own: in-plane shear acts through their fibre and
    matrix modes (Hashin's fibre tension, LaRC03's kinking at a vanishing fibre compression, both
    matrix modes). A failure those modes find is therefore fibre (longitudinal) failure if
    |sigma_11| / X dominates, matrix (transverse) failure if |sigma_22| / Y does, shear failure if
    |tau_12| / S12 does; so a point failed in shear degrades with the shear row of Table 2 and
    counts towards the chip, as under maximum stress."""
    s11, s22, t12 = sigma_material[:, 0], sigma_material[:, 1], sigma_material[:, 2]
    fibre = np.abs(s11) / np.where(s11 >= 0, s.XT, s.XC)
    matrix = np.abs(s22) / np.where(s22 >= 0, s.YT, s.YC)
    shear = np.abs(t12) / s.S12
    fibre_failed = failed[:, 0] | failed[:, 1]
    matrix_failed = failed[:, 2] | failed[:, 3]
    modes = np.where(fibre_failed & (fibre >= shear), LONGITUDINAL, 0)
    modes |= np.where(matrix_failed & (matrix >= shear), TRANSVERSE, 0)
    by_shear = (fibre_failed & (shear > fibre)) | (matrix_failed & (shear > matrix))
    modes |= np.where(failed[:, 4] | by_shear, SHEAR, 0)
    return modes
