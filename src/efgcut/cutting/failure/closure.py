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
switch changes the stress (and the stored energy) at a fixed displacement. "continuous": a switch
never changes the stress at the strain where it happens. A crack that closes keeps the stress it
had open and adds its restored stiffness only for the strain from there on: each point carries a
stress offset sigma_0 (x-y axes, MPa) and an energy offset psi_0 (N mm/mm^3), sigma = D eps +
sigma_0 and psi = 1/2 eps.D.eps + sigma_0.eps + psi_0, updated at a closure of strain eps* by
sigma_0 += (D_old - D_new) eps* and psi_0 -= 1/2 eps*.(D_old - D_new).eps*, so that stress and
energy are continuous there (the friction of closed faces resists the sliding after they touch,
not the one before). A crack that opens again returns the point to its open secant law (offsets
0), from which cracks of the point that stay closed close again at the strain reached: what that
releases at a fixed displacement, 1/2 (eps - eps*).(D_closed - D_open).(eps - eps*) for one
crack, is not negative. A point whose failure changes keeps its offsets: its stiffness drops
from D_old to D_new at the strain reached, releasing 1/2 eps.(D_old - D_new).eps as under the
secant law. A closed crack
opens when the stress across it turns tensile (by the band's stress), not its strain: under the
continuous law the two differ by the strain at which it closed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ...material import RotatedMaterial, Strengths, closure_flags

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
    how often each point's bits changed at the advance `at` (mm); under the continuous law the
    offsets (module docstring): stress (n_ip, 3) in x-y axes, MPa, and energy (n_ip,), N mm/mm^3
    (None under the secant law)."""

    bits: np.ndarray
    flips: np.ndarray
    at: float = -np.inf
    stress: np.ndarray | None = None
    energy: np.ndarray | None = None

    @classmethod
    def initial(cls, n: int, continuous: bool = False) -> ClosureState:
        offsets = (np.zeros((n, 3)), np.zeros(n)) if continuous else (None, None)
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
        stress = np.where(where[:, None], other.stress, self.stress)
        return replace(self, bits=bits, stress=stress, energy=np.where(where, other.energy, self.energy))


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

    def held_strains(self, eps_xy: np.ndarray, previous: ClosureState, D_previous: np.ndarray) -> np.ndarray | None:
        """(n, 3) x-y strains that decide whether a closed crack opens again: under the continuous
        law those of the intact material at the point's stress, D_intact^-1 (D_previous eps +
        sigma_0) (the stress across the crack turning tensile); None under the secant law (the
        strain itself). D_previous (n, 3, 3): the stiffness the field was solved with."""
        if not self.continuous or previous.offset_stress() is None:
            return None
        sigma = np.einsum("nij,nj->ni", D_previous, eps_xy) + previous.stress
        return np.linalg.solve(self.material.stiffness(), sigma.T).T

    def carried(
        self,
        previous: ClosureState,
        new: ClosureState,
        eps_xy: np.ndarray,
        was_damaged: np.ndarray,
        stiffness_of: Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> ClosureState:
        """new with its offsets under the continuous law (module docstring), new itself under the
        secant law. eps_xy (n_ip, 3): the strains the switch happens at; was_damaged (n_ip,): the
        points damaged before this check (a point damaged now for the first time takes its bits
        with its failure: no switch); stiffness_of(bits, points): the (k, 3, 3) stiffness of the
        points at their new failure with those closure bits. A change of failure keeps a point's
        offsets (its stiffness drops at the strain reached: the release of the secant law); a
        change of bits at the same check then switches at the new failure's stiffness."""
        if not self.continuous:
            return new
        stress, energy = previous.stress.copy(), previous.energy.copy()
        changed = (new.bits != previous.bits) & was_damaged
        closing = changed & ((previous.bits & ~new.bits) == 0)
        # an opening returns the point to its open secant law, from which the cracks that stay
        # closed close again at the strain reached (resetting to their secant law instead would
        # restore their stiffness against the whole strain: measured, that adds energy)
        opening = changed & ~closing
        stress[opening], energy[opening] = 0.0, 0.0
        start = np.where(opening, 0, previous.bits)
        at = np.flatnonzero(closing | (opening & (new.bits != 0)))
        if at.size:
            dD = stiffness_of(start[at], at) - stiffness_of(new.bits[at], at)
            jump = np.einsum("nij,nj->ni", dD, eps_xy[at])
            stress[at] += jump
            energy[at] -= 0.5 * np.einsum("ni,ni->n", eps_xy[at], jump)
        return replace(new, stress=stress, energy=energy)

    def update(
        self,
        eps_xy: np.ndarray,
        previous: ClosureState,
        was_damaged: np.ndarray,
        damaged: np.ndarray,
        advance: float,
        removed: np.ndarray | None = None,
        held: np.ndarray | None = None,
    ) -> ClosureState:
        """The closure of the points damaged now (bits 0 elsewhere) at strains eps_xy (n, 3) in
        x-y axes; was_damaged: the points damaged before (their bits keep the hysteresis and the
        flip limit; the others take the plain sign); removed: points whose bits stay as they were;
        held (n, 3): the strains that decide whether a closed crack opens (`held_strains`; None:
        eps_xy). The offsets stay those of `previous` (`carried` updates them)."""
        n = len(eps_xy)
        bits = np.zeros(n, np.int64)
        at = np.flatnonzero(damaged)
        if at.size:
            eps = eps_xy[at]
            closed = None
            if held is not None:
                h = held[at]
                closed = (self.material.to_material_strains(h), h[:, 1])
            bits[at] = closure_flags(
                self.material.to_material_strains(eps),
                eps[:, 1],
                previous.bits[at],
                ~was_damaged[at],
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
