"""The incremental solution of a cut: tool advance with cutbacks, equilibrium, failure checks.

Each increment advances the tool and solves equilibrium (`efgcut.cutting.equilibrium`), then asks
the failure model (`efgcut.cutting.failure`) for the damage state on the converged field. If the
state changed, the stiffness changes at the points concerned and the same advance is
re-equilibrated, until the failure model reports no change or a complete chip. If any Newton
solve in an increment fails, the increment is retried from the last converged state at half the
advance; after a success the advance grows again. A force is only ever recorded from a
converged state.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from ..contact import OPEN, SLIP, STICK, ContactResponse
from ..errors import ConvergenceError
from ..solver.threads import with_serial_openblas
from .chips import ChipRecord, chip_points, remove_chip
from .equilibrium import Counters, Equilibrium, NewtonFailure, initial_tangent
from .failure import MODE_COLUMNS, DamageState, FailureModel, stiffness_change
from .model import CuttingModel

__all__ = [
    "HISTORY_COLUMNS",
    "ConvergenceError",
    "Counters",
    "NewtonFailure",
    "SimulationResult",
    "State",
    "simulate",
]


@dataclass(frozen=True)
class State:
    """A converged state (or the start): all that the next increment needs."""

    advance: float
    u: np.ndarray
    damage: DamageState
    tangential: np.ndarray  # (n_slaves,) friction force history
    slave_positions: np.ndarray  # (n_slaves, 2) current positions
    forces: tuple[float, float] = (0.0, 0.0)
    n_active: int = 0
    n_stick: int = 0
    n_slip: int = 0

    @property
    def modes(self) -> np.ndarray:
        """(n_ip,) failure-mode bit flags of the damage state."""
        return self.damage.modes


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
    chips: list[ChipRecord] = field(default_factory=list)
    #: why the cut ended: "chips" (all wanted cut), "max_advance" (a chip did not complete within
    #: max_advance_mm), "cut_length" or "fine_zone" (the cut reached its end), "no_convergence"
    #: (an increment after the first chip did not converge: the cut ends there, stop_message says why)
    stop_reason: str = "max_advance"
    stop_message: str | None = None
    #: mean and RMS forces after the first chip (see steady_forces), None for a single chip
    steady: dict | None = None
    #: the model as the cut left it (`model` is the one built: the same cloud, with the removed
    #: chips' points at zero weight and the contact points of the surfaces they left)
    final_model: CuttingModel | None = None


#: Columns of history.csv and of the run log, in order; `history_row` fills them.
HISTORY_COLUMNS = (
    "advance_mm",
    "newton_iterations",
    "rel_residual",
    "active_contacts",
    "stick",
    "slip",
    "failure_loops",
    *MODE_COLUMNS,
    "failed_plane",
    "Fc_N_per_mm",
    "Ft_N_per_mm",
    "chips",
)


def history_row(
    state: State, failure: FailureModel, iterations: int, rel_residual: float, loops: int, chips: int = 0
) -> dict:
    row = {
        "advance_mm": state.advance,
        "newton_iterations": iterations,
        "rel_residual": rel_residual,
        "active_contacts": state.n_active,
        "stick": state.n_stick,
        "slip": state.n_slip,
        "failure_loops": loops,
        **failure.counts(state.damage),
        "Fc_N_per_mm": state.forces[0],
        "Ft_N_per_mm": state.forces[1],
        "chips": chips,
    }
    return {name: row[name] for name in HISTORY_COLUMNS}


def _forces(resp: ContactResponse) -> tuple[float, float]:
    """Cutting force (tool on workpiece along +x) and thrust force (along -y), N/mm."""
    total = resp.force.sum(axis=0)
    return float(total[0]), float(-total[1])


@dataclass(frozen=True)
class _Increment:
    state: State
    equilibrium: Equilibrium
    stiffness: sp.csr_matrix
    iterations: int
    rel_residual: float
    loops: int
    chip: bool
    stiffness_damage: DamageState  # the damage `stiffness` is that of (before a completing check)
    response: ContactResponse  # the contact state it converged with


@with_serial_openblas
def simulate(
    model: CuttingModel,
    progress: Callable[[State, dict], None] | None = None,
    log: Callable[[str], None] | None = None,
    tangent: str = "lowrank",
) -> SimulationResult:
    """Advance the tool until the first chip is complete (or max_advance_mm), or, with
    case.chips / case.cut_length_mm, on past it: each completed chip is removed
    (`efgcut.cutting.chips`), the remaining workpiece re-equilibrated at the same advance, and the
    cut goes on until the chips are cut, the cut length is reached, or a chip does not complete
    within max_advance_mm.

    tangent: "lowrank" (the default: one factorisation, contact and damage as Woodbury updates)
    or "direct" (refactorise the full tangent at every Newton iteration, to check the former).
    """
    t_start = time.perf_counter()
    built = model
    case, failure = model.case, model.failure
    counters = Counters()
    state = State(
        advance=0.0,
        u=np.zeros(model.region.n_dof),
        damage=failure.initial_state(),
        tangential=np.zeros(model.n_slaves),
        slave_positions=model.slave_points.copy(),
    )
    committed_K = model.stiffness_intact
    first_tangent, patterns = initial_tangent(tangent, model, committed_K, counters)
    committed_eq = Equilibrium(model, committed_K, first_tangent, counters)
    step = case.increment_mm
    cutbacks_in_row = 0
    history: list[dict] = []
    snapshots = [state]
    emit = log or (lambda s: None)
    emit(", ".join(HISTORY_COLUMNS))
    chips: list[ChipRecord] = []
    first: dict = {}  # the first chip's peak and completing forces: the paper's quantities
    peak = [-np.inf, -np.inf]  # since the start or the last chip
    chip_start = 0.0  # advance at which the present chip began (0, or the last removal)
    wanted = case.chips_wanted
    limit = case.cut_limit_mm if case.multi_chip or case.cut_length_mm is not None else np.inf
    stop, stop_message = "max_advance", None
    force_scale = 0.0
    while True:
        if state.advance >= limit - 1e-12:
            stop = "cut_length" if case.cut_length_mm is not None else "fine_zone"
            break
        if state.advance >= chip_start + case.max_advance_mm - 1e-12:
            stop = "max_advance"
            break
        target = min(state.advance + step, chip_start + case.max_advance_mm, limit)
        if chips and state.n_active == 0 and cutbacks_in_row == 0:
            # nothing touches the tool (after a chip): the workpiece is at rest, so the tool can
            # move up to the nearest contact point's distance without touching anything
            free = _free_advance(model, state, limit - state.advance)
            target = min(
                max(target, state.advance + free - 0.5 * case.increment_mm), chip_start + case.max_advance_mm, limit
            )
        try:
            inc = _increment(model, state, committed_eq, committed_K, target, counters)
        except NewtonFailure as why:
            counters.cutbacks += 1
            cutbacks_in_row += 1
            emit(f"# cutback at advance {target:.6f} mm: {why}; increment {step:.3g} -> {step / 2:.3g} mm")
            if cutbacks_in_row > case.max_cutbacks or step * 0.5 < case.min_increment * (1 - 1e-12):
                message = (
                    f"the solution did not converge at tool advance {target:.6g} mm after "
                    f"{cutbacks_in_row - 1} cutback(s) (increment {step:.3g} mm; limits: max_cutbacks "
                    f"{case.max_cutbacks}, min_increment_mm {case.min_increment:.3g}; last: {why}). "
                    f"Fix: raise max_newton_iterations (now {case.max_newton_iterations}) or max_cutbacks "
                    f"(now {case.max_cutbacks}), lower increment_mm (now {case.increment_mm}), or lower "
                    f"contact_penalty (now {case.contact_penalty})"
                )
                if not chips:
                    raise ConvergenceError(message) from None
                # after a chip, what has converged is a result: the cut ends here and says why
                emit(f"# cut ended: {message}")
                stop, stop_message = "no_convergence", message
                break
            step *= 0.5
            continue
        cutbacks_in_row = 0
        counters.increments += 1
        state, committed_eq, committed_K, chip = inc.state, inc.equilibrium, inc.stiffness, inc.chip
        gone = None
        if chip:
            t = time.perf_counter()
            gone = chip_points(model, state.damage, state.advance)
            counters.times["assembly"] += time.perf_counter() - t
            if wanted > 1 and not gone.any():
                # cutting on, a chip counts when it cuts material off: until then the path's
                # failure is kept (and the stiffness brought up to it) and the cut goes on
                emit(f"# chip path complete at advance {state.advance:.6f} mm but no material cut off yet")
                committed_eq, committed_K = _catch_up(model, inc, state.damage)
                chip = False
        fc, ft = state.forces
        peak = [max(peak[0], fc), max(peak[1], ft)]
        row = history_row(state, failure, inc.iterations, inc.rel_residual, inc.loops, len(chips) + chip)
        history.append(row)
        emit(", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in row.values()))
        if counters.increments % max(1, case.output_every) == 0 or chip:
            snapshots.append(state)
        if progress:
            progress(state, row)
        step = min(step * case.growth_factor, case.increment_mm)
        if not chip:
            continue
        if not first:
            first = {"peak": tuple(peak), "forces": state.forces, "advance": state.advance}
        if len(chips) + 1 >= wanted:
            area = float(model.region.weights[gone].sum())
            chips.append(_record(len(chips) + 1, state, peak, area, int(gone.sum())))
            stop = "chips"
            break
        t = time.perf_counter()
        removal = remove_chip(model, state.u, state.damage, committed_K, gone, state.advance)
        chips.append(_record(len(chips) + 1, state, peak, removal.area_mm2, removal.points))
        emit(
            f"# chip {len(chips)} removed at advance {state.advance:.6f} mm: {removal.points} integration points, "
            f"{removal.area_mm2:.4g} mm^2, {int(removal.pinned_nodes.sum())} nodes pinned"
        )
        before = (model, failure, state, committed_eq, committed_K)
        model, failure, committed_K = removal.model, removal.model.failure, removal.stiffness
        counters.times["assembly"] += time.perf_counter() - t
        kept = removal.kept_slaves
        base = replace(
            state,
            u=removal.u,
            damage=removal.damage,
            tangential=np.concatenate([state.tangential[kept], np.zeros(model.n_slaves - len(kept))]),
            # from the rows and field the contact points have now (pinned nodes take no part)
            slave_positions=model.slave_points + (model.slave_rows @ removal.u).reshape(-1, 2),
        )
        # the remaining workpiece, re-equilibrated at the same advance without the chip
        # from here on the residual is measured against at least the force the first chip took
        force_scale = max(force_scale, float(np.hypot(*state.forces)), float(np.hypot(*first["peak"])))
        committed_eq = Equilibrium(
            model,
            committed_K,
            initial_tangent(tangent, model, committed_K, counters, patterns)[0],
            counters,
            force_scale,
        )
        try:
            inc = _increment(model, base, committed_eq, committed_K, state.advance, counters)
        except NewtonFailure as why:
            stop_message = (
                f"the workpiece did not come to equilibrium after chip {len(chips)} was removed at tool advance "
                f"{state.advance:.6g} mm ({why}). Fix: lower increment_mm (now {case.increment_mm}) or "
                f"contact_penalty (now {case.contact_penalty})"
            )
            emit(f"# cut ended: {stop_message}")
            model, failure, state, committed_eq, committed_K = before
            stop = "no_convergence"
            break
        state, committed_eq, committed_K = inc.state, inc.equilibrium, inc.stiffness
        if inc.chip:
            # the failure that completed the chip already completes the next: the removal takes
            # it at the next increment
            emit(f"# a further chip path is complete right after chip {len(chips)}")
        row = history_row(state, failure, inc.iterations, inc.rel_residual, inc.loops, len(chips))
        history.append(row)
        emit(", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in row.values()))
        snapshots.append(state)
        peak = list(state.forces)
        chip_start = state.advance
        step = case.increment_mm
    if snapshots[-1] is not state:
        snapshots.append(state)
    if patterns is not None:
        # a factor used again after a cutback is refactorised inside its solve: count it as a
        # factorisation, and its time as factorisation rather than solve
        counters.restored_factorizations = patterns.n_restored
        counters.factorizations += patterns.n_restored
        counters.times["factorization"] += patterns.restore_seconds
        counters.times["solve"] -= patterns.restore_seconds
    if first:
        first_peak, first_forces = first["peak"], first["forces"]
    else:
        first_peak = tuple(peak) if history else state.forces
        first_forces = state.forces
    return SimulationResult(
        model=built,
        final=state,
        history=history,
        snapshots=snapshots,
        chip_complete=bool(first),
        cutting_force=first_forces[0],
        thrust_force=first_forces[1],
        peak_cutting_force=first_peak[0],
        peak_thrust_force=first_peak[1],
        advance_at_chip=first.get("advance"),
        counters=counters,
        wall_time_s=time.perf_counter() - t_start,
        chips=chips,
        stop_reason=stop,
        stop_message=stop_message,
        steady=steady_forces(history, chips),
        final_model=model,
    )


def _record(index: int, state: State, peak, area: float, points: int) -> ChipRecord:
    return ChipRecord(index, state.advance, area, points, state.forces[0], state.forces[1], peak[0], peak[1])


def _catch_up(model: CuttingModel, inc: _Increment, damage: DamageState) -> tuple[Equilibrium, sp.csr_matrix]:
    """The committed tangent and stiffness of an increment brought up to `damage` (the check
    that completes a chip path is not re-equilibrated, so its changes are not in them yet)."""
    eq, K = inc.equilibrium, inc.stiffness
    points = model.failure.changed_points(inc.stiffness_damage, damage)
    if points.size == 0:
        return eq, K
    change = stiffness_change(
        model.region,
        model.pattern,
        points,
        model.failure.point_stiffness(inc.stiffness_damage, points),
        model.failure.point_stiffness(damage, points),
    )
    if not change.g.size:
        return eq, K
    K = model.pattern.matrix(K.data + change.data)
    return eq.damaged(K, change, inc.response.base_tangent(model.contact_law)), K


def _free_advance(model: CuttingModel, state: State, most: float) -> float:
    """How far the tool can move (+x, mm, at most `most`) before it touches a contact point of a
    workpiece at rest: marched by the nearest point's distance, which the tool cannot close by
    more than it moves."""
    if model.n_slaves == 0:
        return most
    d, tol = 0.0, 0.01 * model.case.increment_mm
    for _ in range(200):
        gap = float(model.tool.query(state.slave_positions, state.advance + d, model.slave_below).gap.min())
        if gap <= tol or d >= most:
            break
        d += gap
    return min(d, most)


def steady_forces(history: list[dict], chips: list[ChipRecord]) -> dict | None:
    """Mean and RMS of Fc and Ft over the advance after the first chip (N/mm), weighted by the
    advance (each increment counts by its length), with the advance they cover: from the first
    chip's removal to the end of the cut. None unless a second chip completed."""
    if len(chips) < 2:
        return None
    a1 = chips[0].advance_mm
    rows = [r for r in history if r["advance_mm"] >= a1]
    # from the state after the first removal (the last row at a1) on
    start = max(i for i, r in enumerate(rows) if r["advance_mm"] <= a1 + 1e-15)
    rows = rows[start:]
    a = np.array([r["advance_mm"] for r in rows])
    if len(a) < 2 or a[-1] - a[0] <= 0:
        return None
    out = {"from_mm": float(a[0]), "to_mm": float(a[-1])}
    for key, col in (("cutting", "Fc_N_per_mm"), ("thrust", "Ft_N_per_mm")):
        f = np.array([r[col] for r in rows])
        span = a[-1] - a[0]
        out[f"mean_{key}_force"] = float(np.trapezoid(f, a) / span)
        out[f"rms_{key}_force"] = float(np.sqrt(np.trapezoid(f**2, a) / span))
    return out


def _increment(
    model: CuttingModel, base: State, eq: Equilibrium, K: sp.csr_matrix, target: float, counters: Counters
) -> _Increment:
    """Equilibrium at `target`, then failure checks and re-equilibration until nothing changes."""
    case, failure = model.case, model.failure
    sol = eq.solve(base, base.u, target)
    iterations = sol.iterations
    damage = base.damage
    loops = 0
    while True:
        t = time.perf_counter()
        new = failure.evaluate(sol.u, target, damage)
        chip = failure.chip_complete(new, target)
        counters.times["failure"] += time.perf_counter() - t
        if chip or not failure.changed(damage, new):
            if not chip:
                # nothing that needs re-equilibration changed, but the check's history (the
                # largest failure index a point has seen, a failed cutting-plane point) is kept
                damage = new
            break
        loops += 1
        counters.failure_loops += 1
        if loops > case.max_failure_loops:
            raise NewtonFailure(f"failure kept spreading after {case.max_failure_loops} re-equilibrations")
        points = failure.changed_points(damage, new)
        if points.size:
            t = time.perf_counter()
            change = stiffness_change(
                model.region,
                model.pattern,
                points,
                failure.point_stiffness(damage, points),
                failure.point_stiffness(new, points),
            )
            counters.times["assembly"] += time.perf_counter() - t
            # a mode can change without changing the stiffness (separation at a point that has
            # already lost its fibres): then there is nothing to update
            if change.g.size:
                K = model.pattern.matrix(K.data + change.data)
                eq = eq.damaged(K, change, sol.response.base_tangent(model.contact_law))
        damage = new
        sol = eq.solve(base, sol.u, target)
        iterations += sol.iterations
    resp = sol.response
    state = State(
        advance=target,
        u=sol.u,
        damage=damage,
        tangential=np.where(resp.status != OPEN, resp.tangential, 0.0),
        slave_positions=sol.x,
        forces=_forces(resp),
        n_active=int((resp.status != OPEN).sum()),
        n_stick=int((resp.status == STICK).sum()),
        n_slip=int((resp.status == SLIP).sum()),
    )
    # A chip completed on this converged state: the forces reported are the ones that broke it off,
    # the damage the one that completed it.
    if chip:
        state = replace(state, damage=new)
    return _Increment(state, eq, K, iterations, sol.relative_residual, loops, chip, damage, resp)
