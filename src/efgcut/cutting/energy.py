"""The energy balance of a cut (docs/model.md, sec. 6.1): output only, no force depends on it.

Every term is cumulative from the start of the cut, in N mm per mm of cutting width (= N):

- W, the work of the tool: the tool is rigid and moves along +x only, so its work on the workpiece
  is the integral of Fc over its advance, by the trapezoid rule over the increments. An increment
  moves the tool with the damage of its start state, and the failure checks that follow change
  the damage at a fixed advance, where the tool does no work: so the force at the end of the
  interval is the one of the increment's first equilibrium (`Increment.loaded_forces`), before its
  failure checks.
- U, the elastic energy stored in the workpiece, 1/2 u^T K u with the stiffness of the current
  damage state (where a chip completes, the damage that completed it, which the stiffness the
  increment converged with does not hold yet), plus under the continuous closure law the
  offsets' share sum_q w_q (sigma_0,q . eps_q + psi_0,q) (`offset_energy`); it includes the
  supports' penalty terms (part of K; their share, small, is U_supports).
- U_contact, the energy stored in the penalty contact springs: 1/2 f_N^2 / alpha_n (= 1/2 alpha_n
  g^2) plus 1/2 f_T^2 / alpha_t (the elastic part of the tangential spring) over the active points.
- D_friction, the friction dissipation: at a slipping point, |f_T| (the mean of its values at the
  increment's start and end, the trapezoid rule again) times its plastic slip increment (the slip
  less the tangential spring's elastic part, (|f_T*| - |f_T|) / alpha_t with f_T* the trial force,
  >= 0 by the return mapping).
- E_chips, the energy that left with the removed chips: the elastic energy of a chip's points (in
  the damage state that completed it) and the contact energy of the contact points it took along.
- E_released, the energy a removal releases from the workpiece that stays: the drop of U +
  U_contact from just before the removal to the first equilibrium without the chip, less E_chips'
  share (the remaining workpiece springs back from the tool it was loaded by through the chip).
- E_closure, under the unilateral law: what closure changes of cracks that did not fail further
  release at fixed displacement (`closure_release`), negative where closing cracks regain
  stiffness: energy the switch of the law adds, which no force supplies (zero under the
  symmetric law; under the continuous closure law a closing releases nothing and an opening
  releases a non-negative amount to a few 1e-5 of itself, so E_closure does not fall).
- D_failure, the remainder W - U - U_contact - D_friction - E_chips - E_released - E_closure: what
  instant (or progressive) degradation releases at fixed advance, and the round-off of the
  trapezoid rule where the contact set or a point's stick/slip changes within an increment.

On an elastic, frictionless cut the discrete system is conservative, and D_failure is the
trapezoid's error only: nil where the force is linear in the advance (fixed contact set).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from ..contact import SLIP, ContactLaw, ContactResponse
from .failure import closure_offsets

#: history.csv columns of the balance, in order (cumulative, N mm per mm of width).
ENERGY_COLUMNS = (
    "W_tool_Nmm_per_mm",
    "U_elastic_Nmm_per_mm",
    "U_supports_Nmm_per_mm",
    "U_contact_Nmm_per_mm",
    "D_friction_Nmm_per_mm",
    "E_chips_Nmm_per_mm",
    "E_released_Nmm_per_mm",
    "E_closure_Nmm_per_mm",
    "D_failure_Nmm_per_mm",
)

_R = np.array([[0.0, -1.0], [1.0, 0.0]])  # the contact law's tangent t = R n


def elastic_energy(K: sp.spmatrix, u: np.ndarray) -> float:
    """1/2 u^T K u (N mm per mm)."""
    return 0.5 * float(u @ (K @ u))


def contact_energy(law: ContactLaw, response: ContactResponse, select: np.ndarray | None = None) -> float:
    """Energy stored in the penalty springs of the (selected) contact points: 1/2 f_N^2 / alpha_n
    + 1/2 f_T^2 / alpha_t (inactive points carry no force)."""
    fn, ft = response.normal_force, response.tangential
    if select is not None:
        fn, ft = fn[select], ft[select]
    energy = 0.5 * float(fn @ fn) / law.alpha_n
    if law.alpha_t > 0:
        energy += 0.5 * float(ft @ ft) / law.alpha_t
    return energy


def friction_dissipation(
    law: ContactLaw,
    ft_old: np.ndarray,
    positions_old: np.ndarray,
    advance_old: float,
    x: np.ndarray,
    advance: float,
    response: ContactResponse,
) -> float:
    """Friction dissipated over one increment: sum over slipping points of |f_T| |plastic slip|,
    with |f_T| the mean of its start and end values.

    ft_old, positions_old, advance_old: the friction history, contact-point positions and tool
    advance of the converged state the increment starts from; x, advance, response: where it
    converged. The slip relative to the tool is d = x - x_old - (advance - advance_old, 0); its
    tangential part t.d less the elastic part (f_T,old - f_T) / alpha_t is the plastic slip."""
    slipping = response.status == SLIP
    if not slipping.any() or law.alpha_t <= 0:
        return 0.0
    t = response.normal[slipping] @ _R.T
    d = x[slipping] - positions_old[slipping] - np.array([advance - advance_old, 0.0])
    ft = response.tangential[slipping]
    plastic = np.einsum("ni,ni->n", t, d) - (ft_old[slipping] - ft) / law.alpha_t
    # the force over the increment by the trapezoid rule, as the tool's work: exact while a point
    # slips on with a force linear in the advance (|f_T| alone would be first-order accurate)
    return float(np.sum(0.5 * (np.abs(ft_old[slipping]) + np.abs(ft)) * np.abs(plastic)))


def offset_energy(
    model, u: np.ndarray, damage, points: np.ndarray | None = None, eps_test: np.ndarray | None = None
) -> float:
    """The continuous closure law's share of the elastic energy at u, over the (selected) points:
    sum_q w_q (sigma_0,q . (B~_q u) + psi_0,q) (efgcut.cutting.failure.closure); 0 without
    offsets. eps_test: the test strains B~_q u at those points, if the caller has them."""
    closure = closure_offsets(damage)
    if closure is None:
        return 0.0
    region = model.region
    w = region.weights if points is None else region.weights[points]
    if eps_test is None:
        eps_test = (region.test_strain_operator @ u).reshape(-1, 3)
        if points is not None:
            eps_test = eps_test[points]
    return float(w @ closure.offset_energy(eps_test, points))


def chip_energy(model, u: np.ndarray, damage, chip: np.ndarray) -> float:
    """Elastic energy of the integration points `chip` ((n_ip,) bool) at u with the stiffness of
    `damage`: 1/2 sum_q w_q (B~_q u)^T D_q (B_q u), the chip's share of 1/2 u^T K u, plus the
    points' share of `offset_energy`."""
    points = np.flatnonzero(chip)
    if points.size == 0:
        return 0.0
    region = model.region
    eps = (region.strain_operator @ u).reshape(-1, 3)[points]
    eps_test = eps if region.symmetric else (region.test_strain_operator @ u).reshape(-1, 3)[points]
    D = model.failure.point_stiffness(damage, points)
    quadratic = 0.5 * float(np.einsum("q,qi,qij,qj->", region.weights[points], eps_test, D, eps))
    return quadratic + offset_energy(model, u, damage, points, eps_test)


def degradation_release(model, u: np.ndarray, old, new) -> float:
    """The elastic energy at u that the damage change from `old` to `new` releases: 1/2 sum over
    the points whose stiffness changed of w_q (B~_q u)^T (D_old - D_new) (B_q u)."""
    points = model.failure.changed_points(old, new)
    if points.size == 0:
        return 0.0
    mask = np.zeros(model.region.n_points, bool)
    mask[points] = True
    return chip_energy(model, u, old, mask) - chip_energy(model, u, new, mask)


def closure_release(model, u: np.ndarray, old, new) -> float:
    """The share of `degradation_release(model, u, old, new)` that closure changes alone release:
    at the points whose failure did not change but whose closure bits did (a crack closing or
    opening again), negative where closing cracks regain stiffness. A point that fails, or whose
    damage grows, books its whole change to failure, the closure its failure takes with it
    included. 0 without closure bits (symmetric law)."""
    if new.closure is None or old.closure is None:
        return 0.0
    failed = np.zeros(model.region.n_points, bool)
    failed[model.failure.changed_points(old, replace(new, closure=old.closure))] = True
    only = (new.closure.bits != old.closure.bits) & ~failed
    if not only.any():
        return 0.0
    before = replace(new, closure=new.closure.with_offsets_of(old.closure, only))
    return degradation_release(model, u, before, new)


@dataclass
class EnergyLedger:
    """The cumulative terms of a cut, kept by the stepper: `advanced` after each converged
    increment, `removed` for each chip removed, `row` for the history."""

    work: float = 0.0
    friction: float = 0.0
    chips: float = 0.0
    released: float = 0.0
    closure: float = 0.0
    advance: float = 0.0  # of the last state recorded
    force: float = 0.0  # its Fc

    def advanced(
        self, advance: float, loaded_force: float, force: float, friction: float, closure: float = 0.0
    ) -> None:
        """An increment from the last state to `advance`: loaded_force is its Fc before its
        failure checks (the end of the tool's move), force its converged Fc; closure what its
        checks' closure changes released (`closure_release`)."""
        self.work += 0.5 * (self.force + loaded_force) * (advance - self.advance)
        self.friction += friction
        self.closure += closure
        self.advance, self.force = advance, force

    def removed(self, chip: float, released: float) -> None:
        """A chip's removal: the energy that left with it, and what it released from the rest."""
        self.chips += chip
        self.released += released

    def row(
        self,
        model,
        K: sp.spmatrix,
        u: np.ndarray,
        response: ContactResponse,
        release: float = 0.0,
        closure: float = 0.0,
        damage=None,
    ) -> dict:
        """The history columns at a state (u with stiffness K, contact `response`) of `model`;
        release: what the state's damage releases beyond K's (`degradation_release`), closure
        the share of it its closure changes release (`closure_release`); damage: the one K is
        that of (its closure offsets count in U)."""
        U = elastic_energy(K, u) + offset_energy(model, u, damage) - release
        supports = 0.0 if model.supports_stiffness is None else elastic_energy(model.supports_stiffness, u)
        C = contact_energy(model.contact_law, response)
        E_closure = self.closure + closure
        D = self.work - U - C - self.friction - self.chips - self.released - E_closure
        values = (self.work, U, supports, C, self.friction, self.chips, self.released, E_closure, D)
        return dict(zip(ENERGY_COLUMNS, values, strict=True))


def energy_summary(history: list[dict], chips: list, depth_mm: float, steady: dict | None) -> dict:
    """The balance at the end of a cut and the quantities to hold against a material's toughness.

    specific_cutting_energy: mean Fc after the first chip / depth (N/mm^2 = MJ/m^3); None for a
    single chip. The new surface is the machined surface the chips leave, per unit width: each
    chip's area / depth (the length of layer it removed); dissipated_energy_per_surface is
    D_failure when the last chip completed over it (N/mm = kJ/m^2), None without a chip; per_chip:
    the same for each chip."""
    if not history or ENERGY_COLUMNS[0] not in history[-1]:
        return {}
    last = history[-1]
    out = {
        "tool_work": last["W_tool_Nmm_per_mm"],
        "elastic_energy": last["U_elastic_Nmm_per_mm"],
        "contact_energy": last["U_contact_Nmm_per_mm"],
        "friction_dissipation": last["D_friction_Nmm_per_mm"],
        "chip_energy": last["E_chips_Nmm_per_mm"],
        "released_energy": last["E_released_Nmm_per_mm"],
        "closure_energy": last["E_closure_Nmm_per_mm"],
        "failure_dissipation": last["D_failure_Nmm_per_mm"],
        "specific_cutting_energy": steady["mean_cutting_force"] / depth_mm if steady else None,
        "new_surface_mm": None,
        "dissipated_energy_per_surface": None,
    }
    if chips:
        surface = float(sum(c.area_mm2 for c in chips)) / depth_mm
        out["new_surface_mm"] = surface
        out["dissipated_energy_per_surface"] = _at_chip(history, len(chips)) / surface if surface > 0 else None
        out["per_chip"] = per_chip(history, chips, depth_mm)
    return out


def _at_chip(history: list[dict], k: int) -> float:
    """D_failure at the row where chip k completed (the first row that counts it)."""
    return next(r["D_failure_Nmm_per_mm"] for r in history if r["chips"] >= k)


def per_chip(history: list[dict], chips: list, depth_mm: float) -> list[dict]:
    """Each chip's share: D_failure from the previous chip's completion to its own, the machined
    surface it leaves (area / depth) and their ratio (N/mm)."""
    out, before = [], 0.0
    for k, chip in enumerate(chips, start=1):
        at = _at_chip(history, k)
        surface = chip.area_mm2 / depth_mm
        ratio = (at - before) / surface if surface > 0 else None
        out.append({"chip": k, "failure_dissipation": at - before, "new_surface_mm": surface, "per_surface": ratio})
        before = at
    return out
