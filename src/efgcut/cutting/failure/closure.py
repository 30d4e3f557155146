"""Crack closure for the unilateral degradation law (`degradation_law = "unilateral"`).

A damaged point's stiffness depends on whether its cracks are open or closed (the law:
`efgcut.material.failure.unilateral_factors`, docs/model.md sec. 5.3). Which they are is part of
the failure state: the closure bits of every damaged point, evaluated with the criteria on each
converged field, so that a bit that changes re-equilibrates the increment like any stiffness
change. Two guards keep a point from flipping back and forth (chattering): a bit changes only
when the strain across the crack passes a hysteresis band beyond zero, and a point's bits change
at most `MAX_FLIPS` times at one advance (the failure checks and re-equilibrations of one
increment); after that they stay as they are until the tool moves on. Without the second guard
a point whose closed stiffness opens it and whose open stiffness closes it again cycles until
max_failure_loops (measured: docs/model.md sec. 5.3).

Two closure laws (`closure_law`). "secant": the stiffness of the bits acts on the whole strain,
so a crack that closes takes back its stiffness against strains it reached while open, and the
switch changes the stress (and the stored energy) at a fixed displacement. "continuous": a crack
closes at the strain eps* where it is found closed, and the stiffness its closure restores,
A = D_closed - D_open (the point's failure, its bits against all open), acts on the strain from
there on: sigma = D_open eps + A (eps - eps*), psi = 1/2 eps.D_open.eps + 1/2 (eps - eps*).A.(eps -
eps*) (the friction of closed faces resists the sliding after they touch, not the one before).
Whenever a point's bits change (a crack closes, or opens, or another closes) its closed cracks
close again at the strain reached (eps* = eps): a closure then changes neither stress nor energy,
and an opening, or a second closure, releases 1/2 (eps - eps*).A.(eps - eps*) >= 0 to a few 1e-5
of itself (closure only raises the stiffness factors; regaining E1 lowers nu21, so A is positive
semi-definite only nearly). A point has the bits of the crack families its failure has, and no
others (`efgcut.material.crack_families`): a bit that could not change its stiffness neither
counts as a switch nor uses up its flips; a family a point gains takes the plain sign of its
strain, like a point damaged for the first time. A point that fails
further keeps eps* (its A and D_open change at the strain reached: a release booked to failure),
unless its bits change in the same check (then the switch's rule holds). A point damaged for the first time takes its
bits with eps* = 0 (its cracks form closed where the strain across them is compressive, as under
the secant law). Stored per point as offsets: stress sigma_0 = -A eps* (x-y axes, MPa) and energy
psi_0 = 1/2 eps*.A.eps* (N mm/mm^3), so that sigma = D eps + sigma_0, psi = 1/2 eps.D.eps +
sigma_0.eps + psi_0 with D the point's stiffness. A closed crack opens when the strain across it
exceeds the strain it closed at by the band (eps - eps*: its faces part where they met; with
eps* = 0, the secant law's test).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ...material import (
    ALL_FAMILIES,
    FIBRE_CLOSED,
    MATRIX_CLOSED,
    PLANE_CLOSED,
    RotatedMaterial,
    Strengths,
    closure_flags,
)

#: The hysteresis band of each crack family, as a fraction of the family's tensile initiation
#: strain (X_T / E1 across a fibre crack, Y_T / E2 across a matrix crack and the cutting plane).
CLOSURE_BAND = 0.01
#: Changes of a point's closure bits allowed at one advance (a change and its reversal).
MAX_FLIPS = 2


#: The closure laws (see the module docstring).
CLOSURE_LAWS = ("secant", "continuous")


@dataclass(frozen=True)
class ClosureState:
    """The closure part of a failure state: bits (n_ip,) of the damaged points, and flips (n_ip,)
    how often each point's bits changed at the advance `at` (mm); under the continuous law
    (module docstring) strain (n_ip, 3), eps* in x-y axes, and the offsets it gives: stress
    (n_ip, 3), MPa, and energy (n_ip,), N mm/mm^3 (all None under the secant law)."""

    bits: np.ndarray
    flips: np.ndarray
    at: float = -np.inf
    strain: np.ndarray | None = None
    stress: np.ndarray | None = None
    energy: np.ndarray | None = None

    @classmethod
    def initial(cls, n: int, continuous: bool = False) -> ClosureState:
        offsets = (np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)) if continuous else (None, None, None)
        return cls(np.zeros(n, np.int64), np.zeros(n, np.int64), -np.inf, *offsets)

    def offset_stress(self) -> np.ndarray | None:
        """The stress offsets, None where there are none (secant law, or nothing closed yet)."""
        return self.stress if self.stress is not None and self.stress.any() else None

    def offset_energy(self, eps_test: np.ndarray, points: np.ndarray | None = None) -> np.ndarray:
        """(n,) the offsets' share of the energy density at the (selected) points,
        sigma_0.eps + psi_0 (eps_test (n, 3): the strains at those points); 0 under the secant law."""
        if self.stress is None:
            return np.zeros(len(eps_test))
        stress = self.stress if points is None else self.stress[points]
        energy = self.energy if points is None else self.energy[points]
        return np.einsum("ni,ni->n", stress, eps_test) + energy

    def with_offsets_of(self, other: ClosureState, where: np.ndarray) -> ClosureState:
        """This state with bits and offsets taken from `other` at the (n_ip,) points `where`."""
        bits = np.where(where, other.bits, self.bits)
        if self.stress is None or other.stress is None:
            return replace(self, bits=bits)
        strain = np.where(where[:, None], other.strain, self.strain)
        stress = np.where(where[:, None], other.stress, self.stress)
        energy = np.where(where, other.energy, self.energy)
        return replace(self, bits=bits, strain=strain, stress=stress, energy=energy)


@dataclass(frozen=True)
class CrackClosure:
    """The closure bits of the damaged points from their strains (see the module docstring).
    shear_share: the G12 factor a closed crack keeps at full damage (docs/model.md sec. 5.3)."""

    material: RotatedMaterial
    band: np.ndarray  # (3,) strains: fibre crack, matrix crack, cutting plane
    shear_share: float
    continuous: bool = False  # the closure law: continuous (True) or secant

    @classmethod
    def build(
        cls, material: RotatedMaterial, strengths: Strengths, shear_share: float, law: str = "secant"
    ) -> CrackClosure:
        if law not in CLOSURE_LAWS:
            raise ValueError(f"closure law {law!r} is not one of {CLOSURE_LAWS}")
        m = material.material
        e11, e22 = strengths.XT / m.E1, strengths.YT / m.E2
        return cls(material, CLOSURE_BAND * np.array([e11, e22, e22]), float(shear_share), law == "continuous")

    def initial(self, n: int) -> ClosureState:
        return ClosureState.initial(n, self.continuous)

    def held_strains(self, eps_xy: np.ndarray, previous: ClosureState) -> np.ndarray | None:
        """(n, 3) x-y strains that decide whether a closed crack opens again: under the continuous
        law the strain beyond the one it closed at, eps - eps* (its faces part where they met);
        None under the secant law (the strain itself, eps* = 0)."""
        if not self.continuous:
            return None
        return eps_xy - previous.strain

    def carried(
        self,
        previous: ClosureState,
        new: ClosureState,
        eps_xy: np.ndarray,
        was_damaged: np.ndarray,
        failed: np.ndarray,
        stiffness_of: Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> ClosureState:
        """new with its closure strains and offsets under the continuous law (module docstring),
        new itself under the secant law. eps_xy (n_ip, 3): the strains the check found; was_damaged
        (n_ip,): the points damaged before it; failed (n_ip,): the points whose failure (modes or
        damage) it changed; stiffness_of(bits, points): the (k, 3, 3) stiffness of the points at
        their new failure with those closure bits."""
        if not self.continuous:
            return new
        strain = np.where(was_damaged[:, None], previous.strain, 0.0)
        switched = (new.bits != previous.bits) & was_damaged
        strain[switched] = eps_xy[switched]
        stress, energy = previous.stress.copy(), previous.energy.copy()
        at = np.flatnonzero(switched | failed)
        if at.size:
            A = stiffness_of(new.bits[at], at) - stiffness_of(np.zeros(at.size, np.int64), at)
            stress[at] = -np.einsum("nij,nj->ni", A, strain[at])
            energy[at] = -0.5 * np.einsum("ni,ni->n", strain[at], stress[at])
        return replace(new, strain=strain, stress=stress, energy=energy)

    def update(
        self,
        eps_xy: np.ndarray,
        previous: ClosureState,
        was_damaged: np.ndarray,
        damaged: np.ndarray,
        advance: float,
        removed: np.ndarray | None = None,
        held: np.ndarray | None = None,
        families: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> ClosureState:
        """The closure of the points damaged now (bits 0 elsewhere) at strains eps_xy (n, 3) in
        x-y axes; was_damaged: the points damaged before (their bits keep the hysteresis and the
        flip limit; the others take the plain sign); removed: points whose bits stay as they were;
        held (n, 3): the strains that decide whether a closed crack opens (`held_strains`; None:
        eps_xy); families: (before, now), (n,) the closure bits of the crack families each point
        had before and has now (`efgcut.material.crack_families`; None: all three at every damaged
        point). The offsets stay those of `previous` (`carried` updates them)."""
        n = len(eps_xy)
        bits = np.zeros(n, np.int64)
        at = np.flatnonzero(damaged)
        if at.size:
            eps = eps_xy[at]
            closed = None
            if held is not None:
                h = held[at]
                closed = (self.material.to_material_strains(h), h[:, 1])
            if families is None:
                had, has = np.where(was_damaged[at], ALL_FAMILIES, 0), np.full(at.size, ALL_FAMILIES)
            else:
                had, has = families[0][at], families[1][at]
            fresh = (had[:, None] & np.array([FIBRE_CLOSED, MATRIX_CLOSED, PLANE_CLOSED])[None]) == 0
            bits[at] = has & closure_flags(
                self.material.to_material_strains(eps),
                eps[:, 1],
                previous.bits[at],
                fresh,
                self.band,
                closed,
            )
        flips = previous.flips if advance == previous.at else np.zeros(n, np.int64)
        keep = flips >= MAX_FLIPS
        if removed is not None:
            keep = keep | removed
        bits = np.where(keep, previous.bits, bits)
        flips = flips + ((bits != previous.bits) & was_damaged)
        return replace(previous, bits=bits, flips=flips, at=advance)
