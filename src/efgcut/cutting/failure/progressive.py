"""Energy-regularised progressive damage (crack band) beside the instant model."""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ...assembly import Region, stresses
from ...errors import SettingError
from ...material import (
    FIBRE_CLOSED,
    LONGITUDINAL,
    MATRIX_CLOSED,
    SHEAR,
    TRANSVERSE,
    Degradation,
    RotatedMaterial,
    Strengths,
    families_of,
    unilateral_factors,
)
from ...material.damage import (
    MODE_LABELS,
    Criterion,
    damage_from_index,
    dissipated_energy_density,
    softening_beta,
)
from .closure import ClosureState, CrackClosure
from .state import ProgressiveState, closure_changed, failure_counts
from .zone import CuttingZone

#: The factor channel (Table 2 row) each damage mode degrades with.
_MODE_FLAG = np.array([LONGITUDINAL, LONGITUDINAL, TRANSVERSE, TRANSVERSE, SHEAR])
#: Under unilateral degradation, the crack family of each mode whose closure restores stiffness:
#: the tensile modes and shear; the compressive modes (a crushed or kinked point) stay symmetric.
_MODE_CRACK = np.array([FIBRE_CLOSED, 0, MATRIX_CLOSED, 0, MATRIX_CLOSED])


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
    closure: CrackClosure | None = None  # None: symmetric degradation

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

    def initial_state(self) -> ProgressiveState:
        return ProgressiveState(
            modes=np.zeros(self.region.n_points, np.int64),
            index=np.zeros((len(self.points), 5)),
            damage=np.zeros((len(self.points), 5)),
            closure=None if self.closure is None else self.closure.initial(self.region.n_points),
        )

    def factors(self, damage: np.ndarray, closure: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) stiffness factors on (E1, E2, G12) of (n, 5) damage; closure: (n,) the closure
        bits under unilateral degradation (`efgcut.material.unilateral_factors`)."""
        if self.closure is None or closure is None:
            f = 1.0 - damage[:, :, None] * (1.0 - self._residual_factors[None])
            return f.min(axis=1)
        return unilateral_factors(self._residual_factors, damage, _MODE_CRACK, closure, self.closure.shear_share)

    def point_stiffness(self, state: ProgressiveState, points: np.ndarray | None = None) -> np.ndarray:
        n = self.region.n_points
        factors = np.ones((n, 3))
        closure = None if state.closure is None else state.closure.bits[self.points]
        factors[self.points] = self.factors(state.damage, closure)
        if points is not None:
            factors = factors[points]
        return self.material.stiffness(factors)

    def evaluate(self, u: np.ndarray, advance: float, state: ProgressiveState) -> ProgressiveState:
        # strain-driven: the indices are those of the effective (undamaged) stress
        eps = (self._zone_strain @ u).reshape(-1, 3)
        sigma = self.material.to_material_axes(stresses(self.D_intact, eps))
        index = np.maximum(state.index, self.criterion.indices(sigma, self.strengths))
        target = np.maximum(damage_from_index(index, self.beta), state.damage)
        if state.chips.removed is not None:
            target = np.where(state.chips.removed[self.points, None], state.damage, target)
        grown = target - state.damage
        apply = (grown >= self.tolerance) | ((target >= FULLY_DAMAGED) & (state.damage < FULLY_DAMAGED))
        damage = np.where(apply, target, state.damage)
        modes = state.modes
        if apply.any():
            full = damage >= FULLY_DAMAGED
            flags = np.bitwise_or.reduce(np.where(full, _MODE_FLAG[None, :], 0), axis=1)
            modes = state.modes.copy()
            modes[self.points] = flags
        modes = state.chips.frozen(state.modes, modes)
        closure = self._closure(eps, state, damage, advance)
        return replace(state, modes=modes, index=index, damage=damage, closure=closure)

    def _closure(
        self, eps: np.ndarray, state: ProgressiveState, damage: np.ndarray, advance: float
    ) -> ClosureState | None:
        """(n_ip,) closure bits of the damaged zone points at the zone's strains eps (n_zone, 3)."""
        if self.closure is None:
            return None
        n = self.region.n_points
        before = np.zeros(n, bool)
        before[self.points] = np.any(state.damage > 0, axis=1)
        now = np.zeros(n, bool)
        now[self.points] = np.any(damage > 0, axis=1)
        eps_all = np.zeros((n, 3))
        eps_all[self.points] = eps
        families = (np.zeros(n, np.int64), np.zeros(n, np.int64))
        families[0][self.points] = families_of(state.damage > 0, _MODE_CRACK)
        families[1][self.points] = families_of(damage > 0, _MODE_CRACK)
        held = self.closure.held_strains(eps_all, state.closure)
        new = self.closure.update(eps_all, state.closure, before, now, advance, state.chips.removed, held, families)
        zone_index = np.full(n, -1)
        zone_index[self.points] = np.arange(len(self.points))

        def stiffness_of(bits: np.ndarray, points: np.ndarray) -> np.ndarray:
            return self.material.stiffness(self.factors(damage[zone_index[points]], bits))

        grown = np.zeros(n, bool)
        grown[self.points] = np.any(damage != state.damage, axis=1)
        return self.closure.carried(state.closure, new, eps_all, before, grown, stiffness_of)

    def changed(self, old: ProgressiveState, new: ProgressiveState) -> bool:
        return bool(np.any(new.damage != old.damage)) or bool(closure_changed(old, new).any())

    def changed_points(self, old: ProgressiveState, new: ProgressiveState) -> np.ndarray:
        grown = np.zeros(self.region.n_points, bool)
        grown[self.points] = np.any(new.damage != old.damage, axis=1)
        return np.flatnonzero(grown | closure_changed(old, new))

    def broken(self, state: ProgressiveState) -> np.ndarray:
        cracked = np.zeros(self.region.n_points, bool)
        cracked[self.points] = np.any(state.damage >= FULLY_DAMAGED, axis=1)
        return cracked

    def chip_complete(self, state: ProgressiveState, advance: float) -> bool:
        zone = self.zone
        cracked = state.chips.counted(self.broken(state))
        if not cracked[zone.top_points].any():
            return False
        return zone.graph.connects(cracked, zone.near_tip(self.region.points, advance), zone.top_points)

    def rebuilt(self, region: Region) -> ProgressiveFailure:
        return replace(self, region=region)

    def counts(self, state: ProgressiveState) -> dict[str, int]:
        return failure_counts(state)

    def damage_fields(self, state: ProgressiveState) -> dict[str, np.ndarray]:
        out = {}
        for k, label in enumerate(MODE_LABELS):
            field = np.zeros(self.region.n_points)
            field[self.points] = state.damage[:, k]
            out[label] = field
        return out

    def dissipated_energy(self, state: ProgressiveState) -> float:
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
    closure: CrackClosure | None = None,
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
        closure=closure,
    )
