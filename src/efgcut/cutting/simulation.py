"""The incremental solution of a cut: tool advance with cutbacks, equilibrium, failure checks.

Each increment (`efgcut.cutting.equilibrium.solve_increment`) advances the tool and solves
equilibrium, then asks the failure model (`efgcut.cutting.failure`) for the damage state on the
converged field. If the state changed, the stiffness changes at the points concerned and the same
advance is re-equilibrated, until the failure model reports no change or a complete chip. If any
Newton solve in an increment fails, the increment is retried from the last converged state at
half the advance; after a success the advance grows again (`Cutback`). A force is only ever
recorded from a converged state. A completed chip is removed and the rest re-equilibrated
(`efgcut.cutting.chips.cut_chip`); `ChipTally` keeps the chips' quantities.

Where to change what: a new failure model is a class in `efgcut.cutting.failure` and a branch in
its factory (`failure/factory.py`); the stepper does not change. A new stopping rule is a
`StopReason` member (with its text in `_DESCRIPTIONS`) and a test in `Stepper._limit_reached`
(before an increment) or where `Stepper.step` ends the cut.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ConvergenceError, SolverError
from ..solver.threads import with_serial_openblas
from .chips import ChipRecord, SmallStrainCheck, chip_points, cut_chip
from .config import CuttingCase
from .energy import (
    ENERGY_COLUMNS,
    EnergyLedger,
    chip_energy,
    closure_release,
    contact_energy,
    degradation_release,
)
from .equilibrium import (
    PART_COLUMNS,
    Counters,
    Equilibrium,
    Increment,
    NewtonFailure,
    State,
    Tangent,
    initial_tangent,
    solve_increment,
)
from .failure import MODE_COLUMNS, FailureModel
from .model import CuttingModel

__all__ = [
    "HISTORY_COLUMNS",
    "ConvergenceError",
    "Counters",
    "NewtonFailure",
    "SimulationResult",
    "State",
    "Stepper",
    "StopReason",
    "Tangent",
    "simulate",
]


class StopReason(enum.StrEnum):
    """Why a cut ended (SimulationResult.stop_reason; summary.json holds the value)."""

    CHIPS = "chips"  # all the chips wanted were cut
    MAX_ADVANCE = "max_advance"  # a chip did not complete within max_advance_mm
    CUT_LENGTH = "cut_length"  # the cut reached cut_length_mm
    FINE_ZONE = "fine_zone"  # the cut reached the end of the fine zone
    NO_CONVERGENCE = "no_convergence"  # an increment after the first chip did not converge

    def describe(self) -> str:
        """In words, completing "the cut ended by ..."."""
        return _DESCRIPTIONS[self]


_DESCRIPTIONS = {
    StopReason.CHIPS: "the chips asked for",
    StopReason.MAX_ADVANCE: "a chip not completing within max_advance_mm",
    StopReason.CUT_LENGTH: "cut_length_mm",
    StopReason.FINE_ZONE: "the end of the fine zone (raise fine_ahead_mm to cut further)",
    StopReason.NO_CONVERGENCE: "an increment that did not converge (see run.log)",
}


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
    #: why the cut ended (no_convergence: stop_message says why)
    stop_reason: StopReason = StopReason.MAX_ADVANCE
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
    *PART_COLUMNS,
    *ENERGY_COLUMNS,  # the energy balance, cumulative (efgcut.cutting.energy)
)


def history_row(
    state: State,
    failure: FailureModel,
    iterations: int,
    rel_residual: float,
    loops: int,
    chips: int = 0,
    energy: dict | None = None,
) -> dict:
    """One row of the history; energy: the balance's columns (`EnergyLedger.row`), NaN without."""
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
        **state.parts.row(),
        **(energy if energy is not None else dict.fromkeys(ENERGY_COLUMNS, float("nan"))),
    }
    return {name: row[name] for name in HISTORY_COLUMNS}


@dataclass
class Cutback:
    """The step-size policy: start at increment_mm, halve after a failed increment, grow by
    growth_factor after a converged one (up to increment_mm), and give up after max_cutbacks in a
    row or below min_increment_mm."""

    case: CuttingCase
    step: float = field(init=False)
    in_row: int = 0  # failed increments since the last converged one

    def __post_init__(self):
        self.step = self.case.increment_mm

    def failed(self, target: float, why: NewtonFailure) -> str:
        """Count a failed increment at `target`; the log line that says so."""
        self.in_row += 1
        return f"# cutback at advance {target:.6f} mm: {why}; increment {self.step:.3g} -> {self.step / 2:.3g} mm"

    @property
    def exhausted(self) -> bool:
        case = self.case
        return self.in_row > case.max_cutbacks or self.step * 0.5 < case.min_increment * (1 - 1e-12)

    def halve(self) -> None:
        self.step *= 0.5

    def succeeded(self) -> None:
        self.in_row = 0

    def grow(self) -> None:
        self.step = min(self.step * self.case.growth_factor, self.case.increment_mm)

    def restart(self) -> None:
        self.step = self.case.increment_mm

    def message(self, target: float, why: NewtonFailure) -> str:
        """Why the solution did not converge, and what to change."""
        case = self.case
        return (
            f"the solution did not converge at tool advance {target:.6g} mm after "
            f"{self.in_row - 1} cutback(s) (increment {self.step:.3g} mm; limits: max_cutbacks "
            f"{case.max_cutbacks}, min_increment_mm {case.min_increment:.3g}; last: {why}). "
            f"Fix: raise max_newton_iterations (now {case.max_newton_iterations}) or max_cutbacks "
            f"(now {case.max_cutbacks}), lower increment_mm (now {case.increment_mm}), or lower "
            f"contact_penalty (now {case.contact_penalty})"
        )


@dataclass
class ChipTally:
    """The chips of a cut: the records, the largest forces since the start or the last chip, the
    advance the present chip began at, and the first chip's quantities (the paper's)."""

    wanted: int
    records: list[ChipRecord] = field(default_factory=list)
    peak: list[float] = field(default_factory=lambda: [-np.inf, -np.inf])
    start: float = 0.0  # advance at which the present chip began (0, or the last removal)
    first: dict = field(default_factory=dict)  # the first chip's peak, completing forces, advance

    def observe(self, state: State) -> None:
        fc, ft = state.forces
        self.peak = [max(self.peak[0], fc), max(self.peak[1], ft)]

    def completed(self, state: State) -> None:
        """A chip completed at `state` (recorded by `record` once its size is known)."""
        if not self.first:
            self.first = {"peak": tuple(self.peak), "forces": state.forces, "advance": state.advance}

    @property
    def last_wanted(self) -> bool:
        """Whether the chip being completed is the last the cut wants."""
        return len(self.records) + 1 >= self.wanted

    def record(
        self,
        state: State,
        area: float,
        points: int,
        small_strain: SmallStrainCheck | None,
        wedge: tuple[float | None, bool] | None = None,
    ) -> ChipRecord:
        """wedge: with detached_chip = "wedged", the chip's wedge angle (deg; None if not measured)
        and whether it locked."""
        fc, ft = state.forces
        angle, wedged = wedge if wedge is not None else (None, None)
        chip = ChipRecord(
            len(self.records) + 1,
            state.advance,
            area,
            points,
            fc,
            ft,
            self.peak[0],
            self.peak[1],
            small_strain,
            angle,
            wedged,
        )
        self.records.append(chip)
        return chip

    def restart(self, state: State) -> None:
        """The next chip begins at `state` (after a removal)."""
        self.peak = list(state.forces)
        self.start = state.advance

    def force_scale(self, state: State, scale: float) -> float:
        """The force the residual is measured against after a removal: at least the forces that
        completed this chip and the first chip's peak."""
        return max(scale, float(np.hypot(*state.forces)), float(np.hypot(*self.first["peak"])))

    def first_quantities(self, state: State, any_history: bool) -> tuple[tuple, tuple, float | None]:
        """The first chip's (peak, completing forces, advance); without a chip, the peak so far and
        the last forces."""
        if self.first:
            return self.first["peak"], self.first["forces"], self.first["advance"]
        return (tuple(self.peak) if any_history else state.forces), state.forces, None


class Stepper:
    """One cut, increment by increment: `run` calls `step` until it ends the cut. Holds the
    committed state with the equilibrium and stiffness it converged with, and the model the cut
    is on (it changes with each removed chip)."""

    def __init__(
        self,
        model: CuttingModel,
        tangent: Tangent | str = Tangent.LOWRANK,
        progress: Callable[[State, dict], None] | None = None,
        log: Callable[[str], None] | None = None,
    ):
        self.t_start = time.perf_counter()
        self.built = self.model = model
        self.case = case = model.case
        self.tangent, self.progress = Tangent.of(tangent), progress
        self.emit = log or (lambda s: None)
        self.counters = Counters()
        self.state = State.start(model)
        self.K = model.stiffness_intact
        strategy, self.patterns = initial_tangent(self.tangent, model, self.K, self.counters)
        self.eq = Equilibrium(model, self.K, strategy, self.counters)
        self.cutback = Cutback(case)
        # the failure of an increment that failed down to its smallest step, while it is retried
        # with the directional line search (`_cut_back`)
        self.rescuing: NewtonFailure | None = None
        self.chips = ChipTally(case.chips_wanted)
        self.history: list[dict] = []
        self.snapshots = [self.state]
        self.limit = case.cut_limit_mm if case.multi_chip or case.cut_length_mm is not None else np.inf
        self.stop, self.stop_message = StopReason.MAX_ADVANCE, None
        self.force_scale = 0.0
        self.energy = EnergyLedger()
        self.response = None  # the contact state of the committed state
        # du/da of the last converged increment, the predictor of the next one's Newton start
        # (`Equilibrium.start`); None at the start and after a chip's removal
        self.rate: np.ndarray | None = None
        self.stiffness_damage = self.state.damage  # the damage self.K is that of

    def run(self) -> SimulationResult:
        self.emit(", ".join(HISTORY_COLUMNS))
        while self.step():
            pass
        return self.result()

    def _limit_reached(self) -> StopReason | None:
        """The stopping rules tested before an increment."""
        advance, case = self.state.advance, self.case
        if advance >= self.limit - 1e-12:
            return StopReason.CUT_LENGTH if case.cut_length_mm is not None else StopReason.FINE_ZONE
        if advance >= self.chips.start + case.max_advance_mm - 1e-12:
            return StopReason.MAX_ADVANCE
        return None

    def _target(self) -> float:
        state, case, end = self.state, self.case, self.chips.start + self.case.max_advance_mm
        target = min(state.advance + self.cutback.step, end, self.limit)
        if self.chips.records and state.n_active == 0 and self.cutback.in_row == 0:
            # nothing touches the tool (after a chip): the workpiece is at rest, so the tool can
            # move up to the nearest contact point's distance without touching anything
            free = _free_advance(self.model, state, self.limit - state.advance)
            target = min(max(target, state.advance + free - 0.5 * case.increment_mm), end, self.limit)
        return target

    def _commit(self, inc: Increment) -> None:
        self.state, self.eq, self.K = inc.state, inc.equilibrium, inc.stiffness
        self.response, self.stiffness_damage = inc.response, inc.stiffness_damage

    def _account(self, inc: Increment) -> None:
        """The energy balance's share of a converged increment (efgcut.cutting.energy)."""
        state = inc.state
        self.energy.advanced(
            state.advance, inc.loaded_forces[0], state.forces[0], inc.friction_dissipation, inc.closure_release
        )

    def _row(self, inc: Increment, chips: int) -> dict:
        state, release, closure = self.state, 0.0, 0.0
        if self.stiffness_damage is not state.damage:  # a chip completed: K lacks its last damage
            release = degradation_release(self.model, state.u, self.stiffness_damage, state.damage)
            closure = closure_release(self.model, state.u, self.stiffness_damage, state.damage)
        energy = self.energy.row(self.model, self.K, state.u, self.response, release, closure, self.stiffness_damage)
        row = history_row(self.state, self.model.failure, inc.iterations, inc.rel_residual, inc.loops, chips, energy)
        self.history.append(row)
        self.emit(", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in row.values()))
        return row

    def _end(self, reason: StopReason, message: str | None = None) -> bool:
        if message is not None:
            self.emit(f"# cut ended: {message}")
        self.stop, self.stop_message = reason, message
        return False

    def step(self) -> bool:
        """One increment (with its failure loop) and what follows from it: a cutback, a chip's
        removal, or the end of the cut. False once the cut has ended."""
        reason = self._limit_reached()
        if reason is not None:
            return self._end(reason)
        target = self._target()
        eq = self.eq if self.rescuing is None else self.eq.with_directional(True)
        try:
            inc = solve_increment(self.model, self.state, eq, self.K, target, self.counters, self.rate)
        except NewtonFailure as why:
            return self._cut_back(target, why)
        except SolverError as err:
            self.rescuing = None  # the cut ends with the factorisation's error, whatever came first
            if not self.chips.records:
                raise
            # after a chip, what has converged is a result: a factorisation that fails ends the cut
            return self._end(
                StopReason.NO_CONVERGENCE,
                f"the tangent could not be factorised at tool advance {target:.6g} mm after chip "
                f"{len(self.chips.records)} ({err})",
            )
        if self.rescuing is not None:
            self.rescuing = None
            self.counters.directional_rescues += 1
            # the next increment starts with the least-|r| search again
            inc = replace(inc, equilibrium=inc.equilibrium.with_directional(False))
        self.cutback.succeeded()
        self.counters.increments += 1
        self.counters.extrapolated_starts += inc.extrapolated
        moved = inc.state.advance - self.state.advance
        self.rate = (inc.state.u - self.state.u) / moved if moved > 0.0 else None
        self._commit(inc)
        self._account(inc)
        gone = None
        if inc.chip:
            t = time.perf_counter()
            gone = chip_points(self.model, self.state.damage, self.state.advance)
            self.counters.times["assembly"] += time.perf_counter() - t
            if self.chips.wanted > 1 and not gone.any():
                # cutting on, a chip counts when it cuts material off: until then the path's
                # failure is kept (and the stiffness brought up to it) and the cut goes on
                self.emit(f"# chip path complete at advance {self.state.advance:.6f} mm but no material cut off yet")
                self._commit_pending_closure()
                inc = inc.caught_up(self.model)
                self._commit(inc)
        self.chips.observe(self.state)
        row = self._row(inc, len(self.chips.records) + inc.chip)
        if self.counters.increments % max(1, self.case.output_every) == 0 or inc.chip:
            self.snapshots.append(self.state)
        if self.progress:
            self.progress(self.state, row)
        self.cutback.grow()
        if not inc.chip:
            return True
        self.chips.completed(self.state)
        if self.chips.last_wanted:
            region = self.model.region
            check = SmallStrainCheck.of(region, self.state.u, gone)
            self.chips.record(self.state, float(region.weights[gone].sum()), int(gone.sum()), check)
            return self._end(StopReason.CHIPS)
        return self._remove(gone)

    def _cut_back(self, target: float, why: NewtonFailure) -> bool:
        """A failed increment: halved, or once that is exhausted retried at the same step with the
        directional line search (`Equilibrium._line_search`), or the end. The directional search
        is the last resort: where the least-|r| trial lets an increment converge, it converges to
        the equilibrium the paper's grid was measured with, and taking the directional step at
        every failed backtracking changed converging paths (measured: rake 10, theta 90, default
        settings, no convergence at 24.5 um before the first chip; docs/model.md, sec. 6)."""
        if self.rescuing is not None:
            why, self.rescuing = self.rescuing, None  # the first failure says what went wrong
            self.emit(f"# the directional line search did not converge at advance {target:.6f} mm either")
            return self._give_up(target, why)
        self.counters.cutbacks += 1
        self.emit(self.cutback.failed(target, why))
        if not self.cutback.exhausted:
            self.cutback.halve()
            return True
        self.rescuing = why
        self.emit(f"# retrying advance {target:.6f} mm with the directional line search")
        return True

    def _give_up(self, target: float, why: NewtonFailure) -> bool:
        message = self.cutback.message(target, why)
        if not self.chips.records:
            raise ConvergenceError(message) from None
        # after a chip, what has converged is a result: the cut ends here and says why
        return self._end(StopReason.NO_CONVERGENCE, message)

    def _commit_pending_closure(self) -> None:
        """The closure share of the check that completed a chip path (the stiffness does not hold
        it yet: `_row`), booked once that damage becomes the stiffness's."""
        if self.stiffness_damage is not self.state.damage:
            self.energy.closure += closure_release(self.model, self.state.u, self.stiffness_damage, self.state.damage)

    def _remove(self, gone: np.ndarray) -> bool:
        """Remove the chip `gone` that the committed state completed and re-equilibrate the rest
        at the same advance; the cut ends if it does not come to equilibrium."""
        state = self.state
        self._commit_pending_closure()
        self.force_scale = self.chips.force_scale(state, self.force_scale)
        cut = cut_chip(self.model, state, self.K, gone, self.tangent, self.patterns, self.counters, self.force_scale)
        removal = cut.removal
        # stored before the removal (with the damage that completed the chip: `_row`)
        stored = self.history[-1]["U_elastic_Nmm_per_mm"] + self.history[-1]["U_contact_Nmm_per_mm"]
        chip = self._chip_energy(gone, removal.kept_slaves)
        if cut.increment is not None:
            self.energy.removed(chip, stored - chip - cut.increment.loaded_energy)
        check = SmallStrainCheck.of(self.model.region, state.u, gone)
        wedge = None
        if self.case.detached_chip == "wedged" and cut.error is None:
            wedge = (cut.wedge.beta_deg if cut.wedge is not None else None, removal.model.segment is not None)
        n = self.chips.record(state, removal.area_mm2, removal.points, check, wedge).index
        loose = f" ({removal.loose_points} of a piece it left held by nothing)" if removal.loose_points else ""
        self.emit(
            f"# chip {n} removed at advance {state.advance:.6f} mm: {removal.points} integration points{loose}, "
            f"{removal.area_mm2:.4g} mm^2, {int(removal.pinned_nodes.sum())} nodes pinned"
        )
        if wedge is not None:
            angle = "not measured" if wedge[0] is None else f"{wedge[0]:.1f} deg"
            held = "locks: it stays on the rake face" if wedge[1] else "does not lock: it leaves"
            self.emit(f"# chip {n}: wedge angle with the rake face {angle}; {held}")
        if isinstance(cut.error, SolverError):
            return self._end(
                StopReason.NO_CONVERGENCE,
                f"the stiffness of the workpiece left after chip {n} (removed at tool advance {state.advance:.6g} mm) "
                f"could not be factorised: most likely a piece of material the removal left held by nothing "
                f"({cut.error})",
            )
        if cut.error is not None:
            return self._end(
                StopReason.NO_CONVERGENCE,
                f"the workpiece did not come to equilibrium after chip {n} was removed at tool advance "
                f"{state.advance:.6g} mm ({cut.error}). Fix: lower increment_mm (now {self.case.increment_mm}) or "
                f"contact_penalty (now {self.case.contact_penalty})",
            )
        self.model = removal.model
        self._commit(cut.increment)
        self._account(cut.increment)
        if cut.increment.chip:
            # the failure that completed the chip already completes the next: the removal takes
            # it at the next increment, which starts from this state, so the stiffness is brought
            # up to the damage that completed it (the completing check is not re-equilibrated)
            self.emit(f"# a further chip path is complete right after chip {n}")
            self._commit_pending_closure()
            self._commit(cut.increment.caught_up(self.model))
        row = self._row(cut.increment, n)
        self.snapshots.append(self.state)
        if self.progress:  # the workpiece without the chip is a converged state too
            self.progress(self.state, row)
        self.chips.restart(self.state)
        self.cutback.restart()
        self.rate = None
        return True

    def _chip_energy(self, gone: np.ndarray, kept_slaves: np.ndarray) -> float:
        """The energy that leaves with the chip `gone` that the committed state completed: its
        points' elastic energy and that of the contact points it takes along."""
        dropped = np.ones(self.model.n_slaves, bool)
        dropped[kept_slaves] = False
        law = self.model.contact_law
        return chip_energy(self.model, self.state.u, self.state.damage, gone) + contact_energy(
            law, self.response, dropped
        )

    def result(self) -> SimulationResult:
        state = self.state
        if self.snapshots[-1] is not state:
            self.snapshots.append(state)
        self.counters.count_restored(self.patterns)
        peak, forces, advance = self.chips.first_quantities(state, bool(self.history))
        chips = self.chips.records
        return SimulationResult(
            model=self.built,
            final=state,
            history=self.history,
            snapshots=self.snapshots,
            chip_complete=bool(self.chips.first),
            cutting_force=forces[0],
            thrust_force=forces[1],
            peak_cutting_force=peak[0],
            peak_thrust_force=peak[1],
            advance_at_chip=advance,
            counters=self.counters,
            wall_time_s=time.perf_counter() - self.t_start,
            chips=chips,
            stop_reason=self.stop,
            stop_message=self.stop_message,
            steady=steady_forces(self.history, chips),
            final_model=self.model,
        )


@with_serial_openblas
def simulate(
    model: CuttingModel,
    progress: Callable[[State, dict], None] | None = None,
    log: Callable[[str], None] | None = None,
    tangent: Tangent | str = Tangent.LOWRANK,
) -> SimulationResult:
    """Advance the tool until the first chip is complete (or max_advance_mm), or, with
    case.chips / case.cut_length_mm, on past it: each completed chip is removed
    (`efgcut.cutting.chips`), the remaining workpiece re-equilibrated at the same advance, and the
    cut goes on until the chips are cut, the cut length is reached, or a chip does not complete
    within max_advance_mm.

    tangent: Tangent.LOWRANK ("lowrank", the default: one factorisation, contact and damage as
    Woodbury updates) or Tangent.DIRECT ("direct": refactorise the full tangent at every Newton
    iteration, to check the former).
    """
    return Stepper(model, tangent, progress, log).run()


def _free_advance(model: CuttingModel, state: State, most: float) -> float:
    """How far the tool can move (+x, mm, at most `most`) before it touches a contact point of a
    workpiece at rest: marched by the nearest point's distance, which the tool cannot close by
    more than it moves."""
    if model.n_slaves == 0:
        return most
    d, tol = 0.0, 0.01 * model.case.increment_mm
    for _ in range(200):
        gap = float(model.contact_query(state.slave_positions, state.advance + d).gap.min())
        if gap <= tol or d >= most:
            break
        d += gap
    return min(d, most)


def steady_rows(history: list[dict], chips: list[ChipRecord]) -> list[dict] | None:
    """The history rows the mean forces after the first chip cover: from the state after the
    first chip's removal (the last row at its advance) to the end of the cut. None unless a second
    chip completed or they span no advance."""
    if len(chips) < 2:
        return None
    a1 = chips[0].advance_mm
    rows = [r for r in history if r["advance_mm"] >= a1]
    # from the state after the first removal (the last row at a1) on
    start = max(i for i, r in enumerate(rows) if r["advance_mm"] <= a1 + 1e-15)
    rows = rows[start:]
    if len(rows) < 2 or rows[-1]["advance_mm"] - rows[0]["advance_mm"] <= 0:
        return None
    return rows


def advance_mean(rows: list[dict], column: str, power: int = 1) -> float:
    """The mean of a history column's power over the advance the rows span, each increment
    weighted by its length (trapezoidal rule)."""
    a = np.array([r["advance_mm"] for r in rows])
    f = np.array([r[column] for r in rows], float)
    return float(np.trapezoid(f**power, a) / (a[-1] - a[0]))


def steady_forces(history: list[dict], chips: list[ChipRecord]) -> dict | None:
    """Mean and RMS of Fc and Ft over the advance after the first chip (N/mm), weighted by the
    advance (each increment counts by its length), with the advance they cover: from the first
    chip's removal to the end of the cut. None unless a second chip completed."""
    rows = steady_rows(history, chips)
    if rows is None:
        return None
    out = {"from_mm": float(rows[0]["advance_mm"]), "to_mm": float(rows[-1]["advance_mm"])}
    for key, col in (("cutting", "Fc_N_per_mm"), ("thrust", "Ft_N_per_mm")):
        out[f"mean_{key}_force"] = advance_mean(rows, col)
        out[f"rms_{key}_force"] = float(np.sqrt(advance_mean(rows, col, 2)))
    return out
