"""The incremental solution of a cut: tool advance, Newton-Raphson with contact, failure, cutbacks.

Each increment advances the tool, solves equilibrium by full Newton-Raphson with the consistent
contact tangent, then checks failure on the converged state. A failure changes the stiffness and
the same advance is re-equilibrated, until no point fails anew. If any Newton solve in an increment
fails, the increment is retried from the last converged state at half the advance (MODEL.md 6);
after a success the advance grows again. A force is only ever recorded from a converged state.

The elastic stiffness with its supports is factorised once and refactorised only now and then:
contact enters each Newton iteration, and the damage of a small failure check enters the next
solves, as low-rank (Woodbury) updates of the last factorisation (solver.lowrank), so iterations
and most re-equilibrations cost back-substitutions.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
import scipy.sparse as sp

from ..contact import OPEN, SLIP, STICK, ContactResponse, contact_response, tangent_blocks
from ..errors import EfgcutError
from ..material import LONGITUDINAL, SEPARATION, SHEAR, TRANSVERSE, max_stress_modes, primary_index
from ..solver import PatternSolver, factorize
from ..solver.lowrank import LowRankSolver, eigen_terms
from ..solver.threads import with_serial_openblas
from .model import CuttingModel

FAILURE_FLAGS = {"longitudinal": LONGITUDINAL, "transverse": TRANSVERSE, "shear": SHEAR, "separation": SEPARATION}


# A failure check's damage terms go into the low-rank update only while they are few: each one costs
# an extra right-hand side (~0.002 s at 9,300 nodes) against ~0.09 s for a numeric refactorisation,
# and every later solve carries it; at theta = 0 (one thread) 12, 24 and 48 run equally fast.
DAMAGE_UPDATE_MAX_NEW = 24


class ConvergenceError(EfgcutError):
    """The solution could not be continued: names the advance, what failed and the setting to change."""


class NewtonFailure(Exception):
    """One Newton solve did not converge (caught by the stepper, which cuts the increment back)."""


@dataclass(frozen=True)
class State:
    """A converged state (or the start): all that the next increment needs."""

    advance: float
    u: np.ndarray
    modes: np.ndarray            # (n_ip,) failure-mode bit flags
    plane_failed: np.ndarray     # (n_plane,) primary criterion met
    onset: bool                  # chip formation has begun (secondary criterion active)
    tangential: np.ndarray       # (n_slaves,) friction force history
    slave_positions: np.ndarray  # (n_slaves, 2) current positions
    forces: tuple[float, float] = (0.0, 0.0)
    n_active: int = 0
    n_stick: int = 0
    n_slip: int = 0


@dataclass
class Counters:
    increments: int = 0
    newton_iterations: int = 0
    cutbacks: int = 0
    factorizations: int = 0
    back_substitutions: int = 0  # solve calls on a factorisation (a multi-column solve counts once)
    failure_loops: int = 0
    damage_updates: int = 0      # failure checks absorbed as low-rank updates (no factorisation)
    times: dict = field(default_factory=lambda: {"factorization": 0.0, "solve": 0.0, "contact": 0.0,
                                                 "failure": 0.0, "assembly": 0.0})


@dataclass
class SimulationResult:
    model: CuttingModel
    final: State
    history: list[dict]
    snapshots: list[State]
    chip_complete: bool
    cutting_force: float
    thrust_force: float
    peak_cutting_force: float
    peak_thrust_force: float
    advance_at_chip: float | None
    counters: Counters
    wall_time_s: float


class _Equilibrium:
    """Newton-Raphson at a fixed tool advance for a fixed damage state."""

    def __init__(self, model: CuttingModel, stiffness: sp.csr_matrix, counters: Counters, reference: bool = False,
                 patterns: PatternSolver | None = None, base_tangent: np.ndarray | None = None):
        """stiffness: the elastic stiffness with supports, on model.pattern. base_tangent: (n_slaves, 2, 2)
        contact tangent blocks folded into the factorisation; the rest enters as a low-rank update."""
        self.model = model
        self.K = stiffness
        self.counters = counters
        self.reference = reference
        self.base = np.zeros((model.n_slaves, 2, 2)) if base_tangent is None else base_tangent
        self.patterns = patterns
        if reference:
            return
        t = time.perf_counter()
        data = stiffness.data
        if np.any(self.base):
            N = model.slave_rows
            blocks = sp.block_diag(list(self.base), format="csr")
            data = data + model.pattern.data_of(N.T @ blocks @ N)
        self.solver = LowRankSolver(patterns.factor(data), model.slave_rows, model.case.damage_update_rank)
        counters.factorizations += 1
        counters.times["factorization"] += time.perf_counter() - t

    def damaged(self, stiffness: sp.csr_matrix, change: "_StiffnessChange", base_tangent: np.ndarray) -> "_Equilibrium":
        """The equilibrium for the stiffness after a failure check: the damage as a low-rank update
        of this factorisation while its rank allows, else a new factorisation (with base_tangent)."""
        solver = None if self.reference else self.solver.updated(change.U, change.V, change.g, DAMAGE_UPDATE_MAX_NEW)
        if solver is None:
            return _Equilibrium(self.model, stiffness, self.counters, self.reference, self.patterns, base_tangent)
        eq = copy.copy(self)
        eq.K, eq.solver = stiffness, solver
        self.counters.damage_updates += 1
        return eq

    def contact(self, u: np.ndarray, base: State, advance: float) -> tuple[np.ndarray, ContactResponse]:
        m = self.model
        x = m.slave_points + (m.slave_rows @ u).reshape(-1, 2)
        q = m.tool.query(x, advance)
        slip = x - base.slave_positions - np.array([advance - base.advance, 0.0])
        return x, contact_response(q.gap, q.normal, q.dnormal, slip, base.tangential, m.contact_law)

    def solve(self, base: State, u0: np.ndarray, advance: float) -> tuple[np.ndarray, np.ndarray, ContactResponse, int, float]:
        m, case = self.model, self.model.case
        u = u0.copy()
        floor = 1e-9 * m.contact_law.alpha_n * m.workpiece.h_fine
        first = None
        x, resp, r, f_ext = self._residual(u, base, advance)
        self.residuals = []
        for it in range(case.max_newton_iterations + 1):
            norm = float(np.linalg.norm(r))
            scale = max(float(np.linalg.norm(f_ext)), floor)
            self.residuals.append(norm)
            if not np.isfinite(norm):
                raise NewtonFailure(f"non-finite residual at iteration {it}")
            first = norm if first is None else first
            if it > 0 and norm <= case.newton_rtol * scale:
                return u, x, resp, it, norm / scale
            if it == case.max_newton_iterations:
                raise NewtonFailure(f"no convergence in {it} iterations (relative residual {norm / scale:.2e})")
            if it > 3 and norm > 1e6 * max(first, floor):
                raise NewtonFailure(f"diverging at iteration {it} (residual grew {norm / first:.1e} x)")
            t = time.perf_counter()
            if self.reference:
                # plain full Newton: assemble and factorise the whole tangent
                rows, G = tangent_blocks(resp.tangent, resp.status != OPEN)
                N = m.slave_rows[rows]
                Kt = (self.K + N.T @ sp.csr_matrix(G) @ N).tocsr()
                tf = time.perf_counter()
                du = np.asarray(factorize(Kt, case.linear_solver, symmetric=False).solve(-r)).ravel()
                self.counters.factorizations += 1
                self.counters.times["factorization"] += time.perf_counter() - tf
            else:
                delta = resp.tangent - self.base
                rows, G = tangent_blocks(delta, np.abs(delta).max(axis=(1, 2)) > 1e-12 * m.contact_law.alpha_n)
                before = self.solver.n_solves
                du = self.solver.solve(-r, rows, G)
                self.counters.back_substitutions += self.solver.n_solves - before
            self.counters.times["solve"] += time.perf_counter() - t
            self.counters.newton_iterations += 1
            u, x, resp, r, f_ext = self._line_search(u, du, norm, base, advance)
        raise NewtonFailure("unreachable")

    def _residual(self, u, base, advance):
        t = time.perf_counter()
        x, resp = self.contact(u, base, advance)
        f_ext = self.model.slave_rows.T @ resp.force.ravel()
        r = self.K @ u - f_ext
        self.counters.times["contact"] += time.perf_counter() - t
        return x, resp, r, f_ext

    def _line_search(self, u, du, norm, base, advance, max_halvings: int = 12):
        """Backtrack along du while the residual does not fall: stick/slip switches can make a
        full Newton step overshoot and cycle. Cheap: a residual costs one matvec and a contact query.
        Down to 1/4096 of the step: with a heavily damaged chip in contact (rake 10, theta 90) the
        residual still grew at 1/32 of the Newton step, Newton crept and the stepper cut back 15
        times (1,305 iterations, 29 s); with 12 halvings it needs no cutback (799, 20 s)."""
        best = None
        s = 1.0
        for _ in range(max_halvings + 1):
            trial = u + s * du
            out = self._residual(trial, base, advance)
            n = float(np.linalg.norm(out[2]))
            if best is None or n < best[0]:
                best = (n, trial, out)
            if n <= (1.0 - 1e-4 * s) * norm:
                break
            s *= 0.5
        n, trial, (x, resp, r, f_ext) = best
        return trial, x, resp, r, f_ext


def _forces(resp: ContactResponse) -> tuple[float, float]:
    """Cutting force (tool on workpiece along +x) and thrust force (along -y), N/mm."""
    total = resp.force.sum(axis=0)
    return float(total[0]), float(-total[1])


@with_serial_openblas
def simulate(model: CuttingModel, progress: Callable[[State, dict], None] | None = None,
             log: Callable[[str], None] | None = None, reference: bool = False) -> SimulationResult:
    """Advance the tool until the first chip is complete (or max_advance_mm).

    reference=True refactorises the full tangent at every Newton iteration (the plain full-Newton
    path kept to check the fast one); the default uses the low-rank contact update.
    """
    t_start = time.perf_counter()
    case, region = model.case, model.region
    n_ip, n_sl = region.n_points, model.n_slaves
    counters = Counters()
    state = State(advance=0.0, u=np.zeros(region.n_dof), modes=np.zeros(n_ip, np.int64),
                  plane_failed=np.zeros(len(model.plane_points), bool), onset=False,
                  tangential=np.zeros(n_sl), slave_positions=model.slave_points.copy())
    committed_K = model.stiffness_intact
    patterns = None if reference else PatternSolver(model.pattern, case.linear_solver, region.symmetric)
    committed_eq = _Equilibrium(model, committed_K, counters, reference, patterns)
    step = case.increment_mm
    cutbacks_in_row = 0
    history: list[dict] = []
    snapshots = [state]
    peak = [-np.inf, -np.inf]
    chip, at_chip, chip_forces = False, None, (0.0, 0.0)
    emit = log or (lambda s: None)
    emit("advance_mm, newton_iterations, rel_residual, active_contacts, stick, slip, failure_loops, "
         "failed_longitudinal, failed_transverse, failed_shear, failed_plane, Fc_N_per_mm, Ft_N_per_mm")
    while state.advance < case.max_advance_mm - 1e-12 and not chip:
        target = min(state.advance + step, case.max_advance_mm)
        try:
            trial, eq, K, iters, res, loops, chip = _increment(model, state, committed_eq, committed_K, target, counters,
                                                               reference, patterns)
        except NewtonFailure as why:
            counters.cutbacks += 1
            cutbacks_in_row += 1
            emit(f"# cutback at advance {target:.6f} mm: {why}; increment {step:.3g} -> {step / 2:.3g} mm")
            if cutbacks_in_row > case.max_cutbacks or step * 0.5 < case.min_increment * (1 - 1e-12):
                raise ConvergenceError(
                    f"the solution did not converge at tool advance {target:.6g} mm after {cutbacks_in_row - 1} cutback(s) "
                    f"(increment {step:.3g} mm; limits: max_cutbacks {case.max_cutbacks}, min_increment_mm "
                    f"{case.min_increment:.3g}; last: {why}). Fix: raise max_newton_iterations (now {case.max_newton_iterations}) or "
                    f"max_cutbacks (now {case.max_cutbacks}), lower increment_mm (now {case.increment_mm}), or lower "
                    f"contact_penalty (now {case.contact_penalty})") from None
            step *= 0.5
            continue
        cutbacks_in_row = 0
        counters.increments += 1
        state, committed_eq, committed_K = trial, eq, K
        fc, ft = state.forces
        peak = [max(peak[0], fc), max(peak[1], ft)]
        if chip:
            at_chip, chip_forces = state.advance, state.forces
        row = _history_row(state, iters, res, loops)
        history.append(row)
        emit(", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in row.values()))
        if counters.increments % max(1, case.output_every) == 0 or chip:
            snapshots.append(state)
        if progress:
            progress(state, row)
        step = min(step * case.growth_factor, case.increment_mm)
    if snapshots[-1] is not state:
        snapshots.append(state)
    final_forces = chip_forces if chip else state.forces
    if not history:
        peak = list(state.forces)
    return SimulationResult(
        model=model, final=state, history=history, snapshots=snapshots, chip_complete=chip,
        cutting_force=final_forces[0], thrust_force=final_forces[1], peak_cutting_force=peak[0],
        peak_thrust_force=peak[1], advance_at_chip=at_chip, counters=counters, wall_time_s=time.perf_counter() - t_start,
    )


def _increment(model: CuttingModel, base: State, eq: "_Equilibrium", K: sp.csr_matrix, target: float, counters: Counters,
               reference: bool = False, patterns: PatternSolver | None = None):
    """Equilibrium at `target`, then failure checks and re-equilibration until nothing new fails."""
    case = model.case
    u, x, resp, iters, res = eq.solve(base, base.u, target)
    modes, plane_failed, onset = base.modes, base.plane_failed, base.onset
    loops = 0
    while True:
        t = time.perf_counter()
        new_modes, new_plane, new_onset = _check_failure(model, u, target, modes, plane_failed, onset)
        chip = new_onset and _chip_complete(model, new_modes, target)
        counters.times["failure"] += time.perf_counter() - t
        changed = np.flatnonzero(new_modes != modes)
        if chip or (changed.size == 0 and new_onset == onset):
            break
        loops += 1
        counters.failure_loops += 1
        if loops > case.max_failure_loops:
            raise NewtonFailure(f"failure kept spreading after {case.max_failure_loops} re-equilibrations")
        if changed.size:
            t = time.perf_counter()
            change = _stiffness_change(model, changed, modes[changed], new_modes[changed])
            K = model.pattern.matrix(K.data + change.data)
            counters.times["assembly"] += time.perf_counter() - t
            eq = eq.damaged(K, change, resp.base_tangent(model.contact_law))
        modes, plane_failed, onset = new_modes, new_plane, new_onset
        u, x, resp, it2, res = eq.solve(base, u, target)
        iters += it2
    forces = _forces(resp)
    state = State(advance=target, u=u, modes=modes, plane_failed=plane_failed, onset=onset,
                  tangential=np.where(resp.status != OPEN, resp.tangential, 0.0), slave_positions=x, forces=forces,
                  n_active=int((resp.status != OPEN).sum()), n_stick=int((resp.status == STICK).sum()),
                  n_slip=int((resp.status == SLIP).sum()))
    # A chip completed on this converged state: the forces reported are the ones that broke it off.
    if chip:
        state = replace(state, modes=new_modes, plane_failed=new_plane)
    return state, eq, K, iters, res, loops, chip


@dataclass(frozen=True)
class _StiffnessChange:
    """The change of the elastic stiffness at some integration points: its entries on the fixed
    pattern, and the same change as U diag(g) V^T for a low-rank update of a factorisation."""

    data: np.ndarray
    U: sp.csc_matrix
    V: sp.csc_matrix
    g: np.ndarray


def _stiffness_change(model: CuttingModel, points: np.ndarray, old_modes, new_modes) -> _StiffnessChange:
    region = model.region
    dD = point_stiffness(model, new_modes) - point_stiffness(model, old_modes)
    rows = (3 * points[:, None] + np.arange(3)).ravel()
    B_test, B = region.test_strain_operator[rows], region.strain_operator[rows]
    if region.symmetric:
        B_test = B
    U, V, g = eigen_terms(B_test, B, region.weights[points], dD)
    # the stiffness change is assembled from the same terms the factorisation update uses; on the
    # fixed pattern, so that the factorisation's symbolic analysis is reused
    dK = U @ sp.diags(g) @ V.T
    return _StiffnessChange(model.pattern.data_of(dK), U, V, g)


def _update_stiffness(model: CuttingModel, K: sp.csr_matrix, points: np.ndarray, old_modes, new_modes) -> sp.csr_matrix:
    """K plus the change of the elastic stiffness at the integration points whose damage changed."""
    return model.pattern.matrix(K.data + _stiffness_change(model, points, old_modes, new_modes).data)


def point_stiffness(model: CuttingModel, modes: np.ndarray) -> np.ndarray:
    """(n, 3, 3) degraded stiffness in x-y axes for (n,) failure-mode flags: a look-up in the
    stiffness of the 16 flag combinations (rotating one matrix per point costs more)."""
    every = np.arange(2 * SEPARATION)
    return model.material.stiffness(model.degradation.factors(every))[np.asarray(modes)]


def point_stresses(model: CuttingModel, u: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """(n_ip, 3) stresses in x-y axes with the current (degraded) stiffness."""
    eps = (model.region.strain_operator @ u).reshape(-1, 3)
    return np.einsum("nij,nj->ni", point_stiffness(model, modes), eps)


def _check_failure(model: CuttingModel, u: np.ndarray, advance: float, modes, plane_failed, onset):
    modes = modes.copy()
    plane_failed = plane_failed.copy()
    tip_x = model.workpiece.x_tip + advance
    # primary criterion (eq. 21) at the cutting-plane points ahead of the tip: local (intact
    # stiffness at the point), or nonlocal (average of the integration points' stresses)
    if model.nonlocal_plane is None:
        sigma = (model.D_intact @ (model.plane_strain @ u).reshape(-1, 3).T).T
    else:
        sigma = model.nonlocal_plane @ point_stresses(model, u, modes)
    fp = primary_index(sigma, model.normal_strength, model.shear_strength)
    ahead = model.plane_points[:, 0] > tip_x - 1e-12
    newly = ahead & ~plane_failed & (fp >= 1.0)
    if newly.any():
        plane_failed |= newly
        band = model.plane_band
        modes[(band >= 0) & newly[np.maximum(band, 0)]] |= SEPARATION
    if not onset:
        onset = bool(np.any(plane_failed[1:] & plane_failed[:-1]))
    if onset:
        # secondary criterion (eq. 22) in material axes at every integration point
        sig = point_stresses(model, u, modes)
        if model.nonlocal_points is not None:
            sig = model.nonlocal_points @ sig
        s_mat = model.material.to_material_axes(sig)
        modes |= max_stress_modes(s_mat, model.strengths)
    return modes, plane_failed, onset


def _chip_complete(model: CuttingModel, modes: np.ndarray, advance: float) -> bool:
    """Longitudinal or shear failure (with the separated cutting plane) links the cutting zone to y = H."""
    failed = (modes & (LONGITUDINAL | SHEAR | SEPARATION)) > 0
    if not failed[model.top_points].any():
        return False
    tip = np.array([model.workpiece.x_tip + advance, model.workpiece.y_cut])
    near_tip = np.linalg.norm(model.region.points - tip, axis=1) < 3.0 * model.workpiece.h_fine
    sources = near_tip | ((modes & SEPARATION) > 0)
    return model.graph.connects(failed, sources, model.top_points)


def _history_row(state: State, iters: int, res: float, loops: int) -> dict:
    m = state.modes
    return {
        "advance_mm": state.advance, "newton_iterations": iters, "rel_residual": res,
        "active_contacts": state.n_active, "stick": state.n_stick, "slip": state.n_slip, "failure_loops": loops,
        "failed_longitudinal": int(((m & LONGITUDINAL) > 0).sum()), "failed_transverse": int(((m & TRANSVERSE) > 0).sum()),
        "failed_shear": int(((m & SHEAR) > 0).sum()), "failed_plane": int(state.plane_failed.sum()),
        "Fc_N_per_mm": state.forces[0], "Ft_N_per_mm": state.forces[1],
    }
