"""Failure models of the cutting simulation, behind one interface.

A failure model owns everything about material failure in a run: the initiation criteria, how the
damage state evolves from a converged displacement field, the degraded stiffness of each
integration point, and what "broken" means for chip completion. The stepper
(`efgcut.cutting.simulation`) only asks it for a new state, whether that state differs from the
old one, the points whose stiffness changed, and whether the chip is complete; it never looks
inside the state.

`SeedFailure` is the dual scheme of Kahwash, Shyha and Maheri (Composite Structures, 2017): the
primary criterion on the cutting plane ahead of the tool tip (their eq. 21, strengths of their
Table 1) and, once two neighbouring cutting-plane points have failed, the maximum-stress
criterion (eq. 22) at every integration point, with instant stiffness degradation by the factors
of their Table 2.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Protocol

import numpy as np
import scipy.sparse as sp

from ..assembly import Region, strain_operator, strains, stresses
from ..discretisation import PointGraph
from ..discretisation.neighbourhood import GriddedAverage
from ..errors import SettingError
from ..material import (
    LONGITUDINAL,
    SEPARATION,
    SHEAR,
    TRANSVERSE,
    Degradation,
    RotatedMaterial,
    Strengths,
    max_stress_modes,
    primary_index,
)
from ..material.damage import Criterion, damage_from_index, dissipated_energy_density, softening_beta
from ..solver import FixedPattern
from ..solver.lowrank import eigen_terms

#: Failure-mode columns of the history, in order.
MODE_COLUMNS = {
    "failed_longitudinal": LONGITUDINAL,
    "failed_transverse": TRANSVERSE,
    "failed_shear": SHEAR,
}


@dataclass(frozen=True)
class StiffnessChange:
    """The change of the elastic stiffness at some integration points: its entries on the fixed
    pattern, and the same change as U diag(g) V^T for a low-rank update of a factorisation."""

    data: np.ndarray
    U: sp.csc_matrix
    V: sp.csc_matrix
    g: np.ndarray


@dataclass(frozen=True)
class DamageState:
    """The failure state of every integration point after a converged increment.

    modes: (n_ip,) bit flags of the failure modes each point has (LONGITUDINAL, TRANSVERSE,
    SHEAR, SEPARATION). plane_failed: (n_plane,) the primary criterion met at the cutting-plane
    points. onset: chip formation has begun (the secondary criterion is active)."""

    modes: np.ndarray
    plane_failed: np.ndarray
    onset: bool
    #: progressive damage only: (n_ip, 5) largest failure index seen per mode (FT, FC, MT, MC, S)
    #: and the damage the stiffness carries, 0..1 (None for instant degradation)
    index: np.ndarray | None = None
    damage: np.ndarray | None = None
    #: after a chip has been removed (`efgcut.cutting.chips`): (n_ip,) the points that have left
    #: the model, and the broken points that an earlier chip's failure left behind on the new
    #: surfaces, which the next chip's test does not count (None before the first removal)
    removed: np.ndarray | None = None
    settled: np.ndarray | None = None

    def frozen(self, modes: np.ndarray) -> np.ndarray:
        """modes with the removed points' flags kept as they were: what has left the model no
        longer fails."""
        if self.removed is None:
            return modes
        return np.where(self.removed, self.modes, modes)

    def counted(self, broken: np.ndarray) -> np.ndarray:
        """broken (n_ip,) without the removed and the settled points: what the chip test counts."""
        out = broken
        for mask in (self.removed, self.settled):
            if mask is not None:
                out = out & ~mask
        return out


@dataclass(frozen=True)
class CuttingZone:
    """Where the chip forms, for the criteria and the chip test: the cutting-plane points of the
    primary criterion (midpoints of columns of width plane_spacing ahead of the tip at the start),
    the integration points in the band of each column, the points near the free surface y = H,
    and the connectivity graph of the fine zone."""

    x_tip: float  # tool tip at zero advance, mm
    y_cut: float  # the cutting plane, mm
    h_fine: float  # finest cell size, mm
    plane_points: np.ndarray  # (n_plane, 2)
    plane_strain: sp.csr_matrix  # (3 n_plane, n_dof) strains at those points
    plane_band: np.ndarray  # (n_ip,) index of the cutting-plane column a point lies in, or -1
    top_points: np.ndarray  # (n_ip,) bool, within one band height of y = H
    chip_zone: np.ndarray  # (n_ip,) bool, the fine zone where a chip can form
    graph: PointGraph

    def near_tip(self, points: np.ndarray, advance: float) -> np.ndarray:
        """(n,) whether each point lies within 3 finest cells of the tool tip at this advance: the
        sources of a chip's failure path."""
        tip = np.array([self.x_tip + advance, self.y_cut])
        return np.linalg.norm(points - tip, axis=1) < 3.0 * self.h_fine


class FailureModel(Protocol):
    """What the stepper needs of a failure model."""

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


def failure_counts(state: DamageState) -> dict[str, int]:
    """Failed points per mode and failed cutting-plane points: the history's failure columns."""
    out = {name: int(((state.modes & flag) > 0).sum()) for name, flag in MODE_COLUMNS.items()}
    out["failed_plane"] = int(state.plane_failed.sum())
    return out


def stiffness_change(
    region: Region, pattern: FixedPattern, points: np.ndarray, D_old: np.ndarray, D_new: np.ndarray
) -> StiffnessChange:
    """The change of the assembled stiffness when the points' stiffness goes from D_old to D_new
    ((n, 3, 3) each), as entries on the fixed pattern and as the low-rank terms of the same
    change (the stiffness is assembled from the terms a factorisation update uses)."""
    rows = (3 * points[:, None] + np.arange(3)).ravel()
    B = region.strain_operator[rows]
    B_test = B if region.symmetric else region.test_strain_operator[rows]
    U, V, g = eigen_terms(B_test, B, region.weights[points], D_new - D_old)
    dK = U @ sp.diags(g) @ V.T
    return StiffnessChange(pattern.data_of(dK), U, V, g)


def build_cutting_zone(
    region: Region, case, x_tip: float, y_cut: float, h_fine: float, ip_spacing: np.ndarray
) -> CuttingZone:
    """The cutting zone of a workpiece whose tool tip starts at (x_tip, y_cut)."""
    h = case.plane_spacing
    n_plane = int(np.floor((case.fine_ahead_mm - 1e-9) / h))
    plane_points = np.column_stack([x_tip + (np.arange(n_plane) + 0.5) * h, np.full(n_plane, y_cut)])
    psf = region.shape_functions(plane_points, derivatives=True)
    plane_strain = strain_operator(psf.sparse("dphi_dx"), psf.sparse("dphi_dy"))
    ip = region.points
    n_layer = max(2, int(round(case.depth_mm / h_fine)))
    hy = case.depth_mm / n_layer
    k = np.floor((ip[:, 0] - x_tip) / h).astype(int)
    in_band = (np.abs(ip[:, 1] - y_cut) < hy) & (k >= 0) & (k < n_plane)
    chip_zone = (
        (ip[:, 1] >= y_cut - case.fine_below_mm)
        & (ip[:, 0] >= x_tip - case.fine_behind_mm)
        & (ip[:, 0] <= x_tip + case.fine_ahead_mm)
    )
    return CuttingZone(
        x_tip=x_tip,
        y_cut=y_cut,
        h_fine=h_fine,
        plane_points=plane_points,
        plane_strain=plane_strain,
        plane_band=np.where(in_band, k, -1),
        top_points=ip[:, 1] > case.height_mm - hy,
        chip_zone=chip_zone,
        # the chip forms in the finest zone: the connectivity graph covers it (and only it)
        graph=PointGraph.build(ip, ip_spacing, region=chip_zone),
    )


@dataclass(frozen=True)
class SeedFailure:
    """The paper's dual failure scheme with instant degradation (see the module docstring).

    With failure_length (mm) this is the nonlocal model: both criteria read the effective stresses
    (those of the intact material at the current strains: the strain drives failure, as in
    nonlocal damage mechanics, Pijaudier-Cabot and Bazant, J. Engineering Mechanics 113, 1987)
    averaged with a Gaussian weight over that length, in the chip zone. The average of a stress
    singular at the tool tip is finite and tends to a limit as the cloud is refined, so failure
    no longer starts at a load that vanishes with the node spacing. The averaging goes through a
    regular auxiliary grid (`GriddedAverage`), so its memory grows linearly with the cloud."""

    region: Region
    material: RotatedMaterial
    D_intact: np.ndarray
    strengths: Strengths
    degradation: Degradation
    normal_strength: float  # F_n on the cutting plane at this fibre angle, MPa
    shear_strength: float  # F_s, MPa
    zone: CuttingZone
    failure_length: float | None = None
    criterion: Criterion = Criterion()
    name: str = "seed"
    _nonlocal: tuple = field(default=(None, None), repr=False, compare=False)

    def __post_init__(self):
        if self.failure_length is not None:
            ip, w, zone = self.region.points, self.region.weights, self.zone
            # the averages reach 2 lengths beyond the zone that can fail, and no further
            inside = ip[zone.chip_zone]
            reach = 2.0 * self.failure_length
            box = (
                inside[:, 0].min() - reach,
                inside[:, 0].max() + reach,
                inside[:, 1].min() - reach,
                min(inside[:, 1].max() + reach, ip[:, 1].max()),
            )
            points = GriddedAverage.build(inside, ip, w, self.failure_length, box)
            plane = GriddedAverage.build(zone.plane_points, ip, w, self.failure_length, box)
            object.__setattr__(self, "_nonlocal", (points, plane))

    def _effective_stress(self, u: np.ndarray) -> np.ndarray:
        """(n_ip, 3) stresses of the intact material at the current strains (x-y axes)."""
        return stresses(self.D_intact, strains(self.region, u))

    def _averaged(self, sigma: np.ndarray) -> np.ndarray:
        """Stresses averaged over failure_length in the chip zone, the local ones elsewhere."""
        out = sigma.copy()
        out[self.zone.chip_zone] = self._nonlocal[0] @ sigma
        return out

    def initial_state(self) -> DamageState:
        return DamageState(
            modes=np.zeros(self.region.n_points, np.int64),
            plane_failed=np.zeros(len(self.zone.plane_points), bool),
            onset=False,
        )

    @cached_property
    def _stiffness_table(self) -> np.ndarray:
        # the stiffness of all 16 flag combinations: a look-up costs less than rotating per point
        return self.material.stiffness(self.degradation.factors(np.arange(2 * SEPARATION)))

    def point_stiffness(self, state: DamageState, points: np.ndarray | None = None) -> np.ndarray:
        modes = state.modes if points is None else state.modes[points]
        return self._stiffness_table[modes]

    def evaluate(self, u: np.ndarray, advance: float, state: DamageState) -> DamageState:
        modes = state.modes.copy()
        plane_failed = state.plane_failed.copy()
        onset = state.onset
        zone = self.zone
        nonlocal_points, nonlocal_plane = self._nonlocal
        tip_x = zone.x_tip + advance
        # primary criterion (eq. 21) at the cutting-plane points ahead of the tip: local (intact
        # stiffness at the point), or nonlocal (average of the integration points' stresses)
        if nonlocal_plane is None:
            sigma = (self.D_intact @ (zone.plane_strain @ u).reshape(-1, 3).T).T
        else:
            sigma = nonlocal_plane @ self._effective_stress(u)
        fp = primary_index(sigma, self.normal_strength, self.shear_strength)
        ahead = zone.plane_points[:, 0] > tip_x - 1e-12
        newly = ahead & ~plane_failed & (fp >= 1.0)
        if newly.any():
            plane_failed |= newly
            band = zone.plane_band
            modes[(band >= 0) & newly[np.maximum(band, 0)]] |= SEPARATION
        if not onset:
            onset = bool(np.any(plane_failed[1:] & plane_failed[:-1]))
        if onset:
            # secondary criterion (eq. 22) in material axes at every integration point, with the
            # stiffness of the state being checked (separation included)
            if nonlocal_points is None:
                sig = stresses(self._stiffness_table[modes], strains(self.region, u))
            else:
                sig = self._averaged(self._effective_stress(u))
            modes |= self._secondary_modes(self.material.to_material_axes(sig))
        return replace(state, modes=state.frozen(modes), plane_failed=plane_failed, onset=onset)

    def _secondary_modes(self, sigma_material: np.ndarray) -> np.ndarray:
        """Mode flags the secondary criterion finds violated: the paper's eq. 22 exactly, or the
        modes of another criterion whose index is at or above 1.

        Hashin and LaRC03 have no shear mode of their own: in-plane shear acts through their
        fibre and matrix modes (Hashin's fibre tension, LaRC03's kinking at a vanishing fibre
        compression, both matrix modes). A failure those modes find is therefore classified by
        the stress that dominates it, the stress over its strength: fibre (longitudinal) failure
        if |sigma_11| / X does, matrix (transverse) failure if |sigma_22| / Y does, shear failure
        if |tau_12| / S12 does; so a point failed in shear degrades with the shear row of Table 2
        and counts towards the chip, as under maximum stress."""
        if self.criterion.name == "max-stress":
            return max_stress_modes(sigma_material, self.strengths)
        return classified_modes(
            self.criterion.indices(sigma_material, self.strengths) >= 1.0, sigma_material, self.strengths
        )

    def changed(self, old: DamageState, new: DamageState) -> bool:
        return new.onset != old.onset or bool(np.any(new.modes != old.modes))

    def changed_points(self, old: DamageState, new: DamageState) -> np.ndarray:
        return np.flatnonzero(new.modes != old.modes)

    def broken(self, state: DamageState) -> np.ndarray:
        return (state.modes & (LONGITUDINAL | SHEAR | SEPARATION)) > 0

    def chip_complete(self, state: DamageState, advance: float) -> bool:
        """Longitudinal or shear failure (with the separated cutting plane) links the cutting
        zone at the tool tip to the free surface y = H (after a chip: failure that the earlier
        chips did not leave behind)."""
        if not state.onset:
            return False
        zone = self.zone
        failed = state.counted(self.broken(state))
        if not failed[zone.top_points].any():
            return False
        sources = zone.near_tip(self.region.points, advance) | (failed & ((state.modes & SEPARATION) > 0))
        return zone.graph.connects(failed, sources, zone.top_points)

    def rebuilt(self, region: Region) -> SeedFailure:
        # the nonlocal averages are rebuilt with the new weights: removed points drop out of them
        return replace(self, region=region)

    def counts(self, state: DamageState) -> dict[str, int]:
        return failure_counts(state)


#: The factor channel (Table 2 row) each damage mode degrades with.
_MODE_FLAG = np.array([LONGITUDINAL, LONGITUDINAL, TRANSVERSE, TRANSVERSE, SHEAR])


def classified_modes(failed: np.ndarray, sigma_material: np.ndarray, s: Strengths) -> np.ndarray:
    """(n,) mode flags of (n, 5) failed criterion modes (FT, FC, MT, MC, S), each classified by the
    ratio of stress to strength that dominates it (see SeedFailure._secondary_modes)."""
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


def mode_strength_modulus(s: Strengths, material: RotatedMaterial) -> tuple[np.ndarray, np.ndarray]:
    """(5,) initiation strength (MPa) and modulus (MPa) of each damage mode (FT, FC, MT, MC, S)."""
    m = material.material
    return np.array([s.XT, s.XC, s.YT, s.YC, s.S12]), np.array([m.E1, m.E1, m.E2, m.E2, m.G12])


#: Damage at or above this counts as fully damaged (a crack) for the chip test and the counts.
FULLY_DAMAGED = 1.0 - 1e-9


@dataclass(frozen=True)
class ProgressiveFailure:
    """Energy-regularised progressive damage (crack band): see `efgcut.material.damage`.

    At every integration point of the chip zone, five damage variables (fibre tension and
    compression, matrix tension and compression, in-plane shear) grow with the largest failure
    index the point has seen, from initiation (index 1) to full damage, so that each dissipates
    its fracture energy G_k per unit crack area over a band of width l_c (the point's cell size).
    Mode k scales the stiffness towards the paper's Table 2 factors of its row:
    factor = 1 - d_k (1 - f_k), the smallest over the modes. Damage never heals.

    The stiffness follows the damage in steps: a point's damage is applied (and the point
    re-equilibrated) when it has grown by at least `tolerance` or reached full damage, which
    bounds the lag of the secant stiffness behind the damage law.

    The chip is complete when fully damaged points (any mode) link the tool tip to the free
    surface y = H."""

    region: Region
    material: RotatedMaterial
    D_intact: np.ndarray
    strengths: Strengths
    degradation: Degradation
    zone: CuttingZone
    criterion: Criterion
    beta: np.ndarray  # (n_zone, 5) softening ratios of the zone's points
    fracture_energy: np.ndarray  # (5,) G per mode, N/mm
    band_length: np.ndarray  # (n_zone,) l_c, mm
    tolerance: float = 0.05
    name: str = "progressive"

    @cached_property
    def points(self) -> np.ndarray:
        """Integration points that can fail (the chip zone)."""
        return np.flatnonzero(self.zone.chip_zone)

    @cached_property
    def _zone_strain(self) -> sp.csr_matrix:
        rows = (3 * self.points[:, None] + np.arange(3)).ravel()
        return self.region.strain_operator[rows]

    @cached_property
    def _residual_factors(self) -> np.ndarray:
        """(5, 3) Table 2 factors of each mode's row."""
        rows = {
            LONGITUDINAL: self.degradation.longitudinal,
            TRANSVERSE: self.degradation.transverse,
            SHEAR: self.degradation.shear,
        }
        return np.array([rows[f] for f in _MODE_FLAG], float)

    def initial_state(self) -> DamageState:
        n = self.region.n_points
        return DamageState(
            modes=np.zeros(n, np.int64),
            plane_failed=np.zeros(0, bool),
            onset=False,
            index=np.zeros((len(self.points), 5)),
            damage=np.zeros((len(self.points), 5)),
        )

    def factors(self, damage: np.ndarray) -> np.ndarray:
        """(n, 3) stiffness factors on (E1, E2, G12) of (n, 5) damage."""
        f = 1.0 - damage[:, :, None] * (1.0 - self._residual_factors[None])
        return f.min(axis=1)

    def point_stiffness(self, state: DamageState, points: np.ndarray | None = None) -> np.ndarray:
        n = self.region.n_points
        factors = np.ones((n, 3))
        factors[self.points] = self.factors(state.damage)
        if points is not None:
            factors = factors[points]
        return self.material.stiffness(factors)

    def evaluate(self, u: np.ndarray, advance: float, state: DamageState) -> DamageState:
        # strain-driven: the indices are those of the effective (undamaged) stress
        eps = (self._zone_strain @ u).reshape(-1, 3)
        sigma = self.material.to_material_axes(stresses(self.D_intact, eps))
        index = np.maximum(state.index, self.criterion.indices(sigma, self.strengths))
        target = np.maximum(damage_from_index(index, self.beta), state.damage)
        if state.removed is not None:
            target = np.where(state.removed[self.points, None], state.damage, target)
        grown = target - state.damage
        apply = (grown >= self.tolerance) | ((target >= FULLY_DAMAGED) & (state.damage < FULLY_DAMAGED))
        damage = np.where(apply, target, state.damage)
        modes = state.modes
        if apply.any():
            full = damage >= FULLY_DAMAGED
            flags = np.bitwise_or.reduce(np.where(full, _MODE_FLAG[None, :], 0), axis=1)
            modes = state.modes.copy()
            modes[self.points] = flags
        return replace(state, modes=state.frozen(modes), onset=bool(np.any(damage > 0)), index=index, damage=damage)

    def changed(self, old: DamageState, new: DamageState) -> bool:
        return bool(np.any(new.damage != old.damage))

    def changed_points(self, old: DamageState, new: DamageState) -> np.ndarray:
        return self.points[np.any(new.damage != old.damage, axis=1)]

    def broken(self, state: DamageState) -> np.ndarray:
        cracked = np.zeros(self.region.n_points, bool)
        cracked[self.points] = np.any(state.damage >= FULLY_DAMAGED, axis=1)
        return cracked

    def chip_complete(self, state: DamageState, advance: float) -> bool:
        zone = self.zone
        cracked = state.counted(self.broken(state))
        if not cracked[zone.top_points].any():
            return False
        return zone.graph.connects(cracked, zone.near_tip(self.region.points, advance), zone.top_points)

    def rebuilt(self, region: Region) -> ProgressiveFailure:
        return replace(self, region=region)

    def counts(self, state: DamageState) -> dict[str, int]:
        return failure_counts(state)

    def dissipated_energy(self, state: DamageState) -> float:
        """Nominal energy dissipated by damage so far, N mm per mm of thickness (= N): each mode's
        damage charged along its own one-dimensional softening law. It is exact for one mode
        under its own stress with residual factor 0; a residual factor f > 0 keeps a share of the
        stiffness (and of the energy), and modes that degrade the same modulus are each charged
        in full, so it is an upper bound, not the work the secant stiffness actually released."""
        strength, modulus = mode_strength_modulus(self.strengths, self.material)
        density = dissipated_energy_density(state.damage, self.beta, strength[None], modulus[None])
        return float((self.region.weights[self.points] @ density).sum())


def build_progressive(
    region,
    material,
    D_intact,
    strengths,
    degradation,
    zone,
    criterion,
    fracture_energy,
    cell_size: np.ndarray,
    band_factor: float = 1.0,
    tolerance: float = 0.05,
) -> ProgressiveFailure:
    """A ProgressiveFailure whose crack-band length is band_factor x the size of each point's
    cell (cell_size: (n_ip,) square root of the area of the point's background cell, mm)."""
    points = np.flatnonzero(zone.chip_zone)
    band = band_factor * cell_size[points]
    strength, modulus = mode_strength_modulus(strengths, material)
    G = np.asarray(fracture_energy, float)
    beta = softening_beta(band[:, None], strength[None], modulus[None], G[None])
    if np.any(beta >= 1.0):
        mode = int(np.argmax(beta.max(axis=0)))
        names = ("G_ft", "G_fc", "G_mt", "G_mc", "G_s")
        widest = float(2.0 * G[mode] * modulus[mode] / strength[mode] ** 2)
        raise SettingError(
            names[mode],
            f"{G[mode]:g} N/mm is too small for a crack band of {band.max():.3g} mm: the softening law would snap back "
            f"(it needs a band narrower than 2 G E / sigma0^2 = {widest:.3g} mm)",
            "raise the fracture energy, lower crack_band_factor, or refine the cloud",
        )
    return ProgressiveFailure(
        region=region,
        material=material,
        D_intact=D_intact,
        strengths=strengths,
        degradation=degradation,
        zone=zone,
        criterion=criterion,
        beta=beta,
        fracture_energy=G,
        band_length=band,
        tolerance=tolerance,
    )


#: The failure modes whose extent below the machined surface is reported, by name.
SUBSURFACE_MODES = {"longitudinal": LONGITUDINAL, "transverse": TRANSVERSE, "shear": SHEAR}


def subsurface_damage(points: np.ndarray, modes: np.ndarray, y_cut: float, column_mm: float) -> dict:
    """Machining-induced damage below the cutting plane y = y_cut (the machined surface-to-be),
    per failure mode and for any mode: the deepest failed point (max_mm) and the mean over
    columns of width column_mm along the cut of each column's deepest failed point (mean_mm,
    over the columns that have one); 0 where nothing below the plane failed. points: (n, 2)
    integration points, modes: (n,) failure-mode flags (separation on the plane itself does not
    count: it is the cut)."""
    depth = y_cut - points[:, 1]
    below = depth > 1e-9 * max(1.0, abs(y_cut))
    out = {}
    for name, flag in {**SUBSURFACE_MODES, "any": LONGITUDINAL | TRANSVERSE | SHEAR}.items():
        hit = below & ((modes & flag) > 0)
        if not hit.any():
            out[name] = {"max_mm": 0.0, "mean_mm": 0.0}
            continue
        column = np.floor(points[hit, 0] / column_mm).astype(np.int64)
        _, inverse = np.unique(column, return_inverse=True)
        deepest = np.zeros(inverse.max() + 1)
        np.maximum.at(deepest, inverse, depth[hit])
        out[name] = {"max_mm": float(depth[hit].max()), "mean_mm": float(deepest.mean())}
    return out
