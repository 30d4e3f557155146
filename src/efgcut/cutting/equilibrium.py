"""Equilibrium at one tool advance: Newton-Raphson with a line search for a fixed damage state,
and an increment (`solve_increment`): equilibrium, then failure checks and re-equilibration until
the failure model reports no change or a complete chip.

The residual is r(u) = K u + f_0 - f_c(u): the (damaged) elastic stiffness against the penalty
contact forces of the rigid tool, f_0 the internal force of the stress offsets that the continuous
closure law carries (`prestress_force`; none otherwise). Its tangent K + N^T G(u) N changes only
through contact. How the tangent is solved is a strategy:

- `LowRankTangent` (the default) factorises K plus the symmetric part of the contact tangent once
  and brings in the rest of the contact tangent, and the stiffness change of later failure
  checks, as low-rank (Woodbury) updates (`efgcut.solver.lowrank`), so that a Newton iteration
  costs a back-substitution;
- `DirectTangent` assembles and factorises the whole tangent at every iteration: plain full
  Newton, slow, kept to check the fast strategy.

Both give the same iterates to round-off; `Tangent` names them (`simulate(tangent=...)`).
"""

from __future__ import annotations

import copy
import enum
import time
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
import scipy.sparse as sp

from ..assembly import internal_force
from ..contact import OPEN, SLIP, STICK, ContactResponse, contact_response, tangent_blocks
from ..solver import PatternSolver, factorize
from ..solver.lowrank import LowRankSolver
from .energy import closure_release, contact_energy, elastic_energy, friction_dissipation, offset_energy
from .failure import DamageState, StiffnessChange, closings_only, closure_offsets, stiffness_change
from .model import CuttingModel
from .tool import TOOL_PARTS

# A failure check's damage terms go into the low-rank update only while they are few: each one
# costs an extra right-hand side, against a numeric refactorisation, and every later solve
# carries it (the costs, and the limits that ran equally fast: docs/benchmarks.md, "Cutting core").
DAMAGE_UPDATE_MAX_NEW = 24
#: A Newton solve that fails is tried again through a softer stick: first with the stick penalty
#: divided by this, from the same start, then with the true one from that solution. Where a
#: failure check has softened much of the material under the tool, stick and slip can switch back
#: and forth on the contact points from one iterate to the next while the same equations converge
#: from the softer stick's field (measured: docs/benchmarks.md, "Cutting core").
STICK_CONTINUATION = 10.0


class NewtonFailure(Exception):
    """One Newton solve did not converge (the stepper catches it and cuts the increment back)."""


@dataclass
class Counters:
    """Work done by a simulation: what the benchmarks and summary.json report."""

    increments: int = 0
    newton_iterations: int = 0
    cutbacks: int = 0
    factorizations: int = 0  # numeric factorisations, including those that restore an earlier factor
    restored_factorizations: int = 0  # of which: a factor refactorised again after a cutback
    back_substitutions: int = 0  # solve calls on a factorisation (a multi-column solve counts once)
    failure_loops: int = 0
    damage_updates: int = 0  # failure checks absorbed as low-rank updates (no factorisation)
    stick_continuations: int = 0  # failed solves that converged through a softer stick
    extrapolated_starts: int = 0  # converged increments whose Newton started from the extrapolation
    directional_line_searches: int = 0  # Newton steps taken where du . r vanishes (|r| found no descent)
    directional_rescues: int = 0  # increments (and removals' re-equilibrations) saved by the directional search
    times: dict = field(
        default_factory=lambda: {
            "factorization": 0.0,
            "solve": 0.0,
            "contact": 0.0,
            "failure": 0.0,
            "assembly": 0.0,
        }
    )

    def count_restored(self, patterns: PatternSolver | None) -> None:
        """The counts corrected after the run, once: a factor used again after a cutback is
        refactorised inside its solve, so it counts as a factorisation, and its time as
        factorisation rather than solve."""
        if patterns is None:
            return
        self.restored_factorizations = patterns.n_restored
        self.factorizations += patterns.n_restored
        self.times["factorization"] += patterns.restore_seconds
        self.times["solve"] -= patterns.restore_seconds


@dataclass(frozen=True)
class PartForces:
    """A converged state's contact forces split by the part of the tool (`ToolPart`; rows in the
    order of TOOL_PARTS: rake face, edge, clearance face, a chip wedged on the rake face) that
    each contact point touches."""

    # one entry per part of TOOL_PARTS (none touching by default)
    cutting: tuple[float, ...] = (0.0,) * len(TOOL_PARTS)  # Fc per part, N/mm
    thrust: tuple[float, ...] = (0.0,) * len(TOOL_PARTS)  # Ft per part, N/mm
    active: tuple[int, ...] = (0,) * len(TOOL_PARTS)  # active contact points per part

    @classmethod
    def of(cls, response: ContactResponse, part: np.ndarray) -> PartForces:
        """From a contact response and the tool part (n,) of each of its points (inactive points
        carry no force)."""
        n = len(TOOL_PARTS)
        fc = np.bincount(part, weights=response.force[:, 0], minlength=n)
        ft = 0.0 - np.bincount(part, weights=response.force[:, 1], minlength=n)  # no -0.0 where no force
        active = np.bincount(part[response.status != OPEN], minlength=n)
        return cls(tuple(map(float, fc)), tuple(map(float, ft)), tuple(map(int, active)))

    def row(self) -> dict:
        """The history.csv columns of PART_COLUMNS."""
        values = (*self.cutting, *self.thrust, *self.active)
        return dict(zip(PART_COLUMNS, values, strict=True))


#: history.csv's columns of the forces by tool part (PartForces.row fills them): Fc per part,
#: Ft per part (each set sums to Fc / Ft), the active contact points per part.
PART_COLUMNS = (
    *(f"Fc_{name}_N_per_mm" for name in TOOL_PARTS),
    *(f"Ft_{name}_N_per_mm" for name in TOOL_PARTS),
    *(f"contacts_{name}" for name in TOOL_PARTS),
)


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
    #: the forces split by the part of the tool that carries them (`PartForces`)
    parts: PartForces = PartForces()

    @property
    def modes(self) -> np.ndarray:
        """(n_ip,) failure-mode bit flags of the damage state."""
        return self.damage.modes

    @classmethod
    def start(cls, model: CuttingModel) -> State:
        """The undeformed workpiece before the tool touches it."""
        return cls(
            advance=0.0,
            u=np.zeros(model.region.n_dof),
            damage=model.failure.initial_state(),
            tangential=np.zeros(model.n_slaves),
            slave_positions=model.slave_points.copy(),
        )


@dataclass(frozen=True)
class Residual:
    """The residual at one trial displacement, with the contact state it was computed from."""

    x: np.ndarray  # (n_slaves, 2) current positions of the contact points
    response: ContactResponse
    r: np.ndarray  # K u - f_c
    f_ext: np.ndarray  # f_c, the contact forces on the nodal parameters
    part: np.ndarray  # (n_slaves,) the tool part (ToolPart) of each contact point


@dataclass(frozen=True)
class NewtonResult:
    """A converged Newton solve."""

    u: np.ndarray
    x: np.ndarray
    response: ContactResponse
    iterations: int
    relative_residual: float
    part: np.ndarray  # (n_slaves,) the tool part of each contact point


class TangentStrategy(Protocol):
    """How the Newton correction du = -(K + N^T G N)^-1 r is computed for a stiffness K."""

    def correction(self, r: np.ndarray, response: ContactResponse) -> np.ndarray: ...

    def damaged(
        self, stiffness: sp.csr_matrix, change: StiffnessChange, base_tangent: np.ndarray
    ) -> TangentStrategy: ...


class DirectTangent:
    """Assemble and factorise the full tangent at every Newton iteration (plain full Newton)."""

    def __init__(self, model: CuttingModel, stiffness: sp.csr_matrix, counters: Counters):
        self.model, self.K, self.counters = model, stiffness, counters

    def correction(self, r: np.ndarray, response: ContactResponse) -> np.ndarray:
        m = self.model
        rows, G = tangent_blocks(response.tangent, response.status != OPEN)
        N = m.slave_rows[rows]
        Kt = (self.K + N.T @ sp.csr_matrix(G) @ N).tocsr()
        t = time.perf_counter()
        factor = factorize(Kt, m.case.linear_solver, symmetric=False)
        self.counters.factorizations += 1
        self.counters.times["factorization"] += time.perf_counter() - t
        self.counters.back_substitutions += 1
        return np.asarray(factor.solve(-r)).ravel()

    def damaged(self, stiffness, change, base_tangent) -> DirectTangent:
        return DirectTangent(self.model, stiffness, self.counters)


class LowRankTangent:
    """One factorisation of K plus the symmetric contact tangent base_tangent; the rest of the
    contact tangent and later damage enter as low-rank updates of it."""

    def __init__(
        self,
        model: CuttingModel,
        stiffness: sp.csr_matrix,
        counters: Counters,
        patterns: PatternSolver,
        base_tangent: np.ndarray | None = None,
    ):
        """stiffness: the elastic stiffness with supports, on model.pattern. base_tangent:
        (n_slaves, 2, 2) contact tangent blocks folded into the factorisation."""
        self.model, self.counters, self.patterns = model, counters, patterns
        self.base = np.zeros((model.n_slaves, 2, 2)) if base_tangent is None else base_tangent
        t = time.perf_counter()
        data = stiffness.data
        if np.any(self.base):
            N = model.slave_rows
            blocks = sp.block_diag(list(self.base), format="csr")
            data = data + model.pattern.data_of(N.T @ blocks @ N)
        self.solver = LowRankSolver(patterns.factor(data), model.slave_rows, model.case.damage_update_rank)
        counters.factorizations += 1
        counters.times["factorization"] += time.perf_counter() - t

    def correction(self, r: np.ndarray, response: ContactResponse) -> np.ndarray:
        delta = response.tangent - self.base
        significant = np.abs(delta).max(axis=(1, 2)) > 1e-12 * self.model.contact_law.alpha_n
        rows, G = tangent_blocks(delta, significant)
        before = self.solver.n_solves
        du = self.solver.solve(-r, rows, G)
        self.counters.back_substitutions += self.solver.n_solves - before
        return du

    def damaged(self, stiffness, change, base_tangent) -> LowRankTangent:
        """The damage as a low-rank update of this factorisation while its rank allows, else a
        new factorisation (with base_tangent)."""
        solver = self.solver.updated(change.U, change.V, change.g, DAMAGE_UPDATE_MAX_NEW)
        if solver is None:
            return LowRankTangent(self.model, stiffness, self.counters, self.patterns, base_tangent)
        new = copy.copy(self)  # the same factorisation and contact base, the updated solver
        new.solver = solver
        self.counters.damage_updates += 1
        return new


class Tangent(enum.StrEnum):
    """Which tangent strategy a run solves with (the strings are accepted too)."""

    LOWRANK = "lowrank"  # LowRankTangent, the default
    DIRECT = "direct"  # DirectTangent, to check it

    @classmethod
    def of(cls, kind: Tangent | str) -> Tangent:
        try:
            return cls(kind)
        except ValueError:
            raise ValueError(f"tangent must be one of {TANGENTS}, not {kind!r}") from None


TANGENTS = tuple(t.value for t in Tangent)


def initial_tangent(
    kind: Tangent | str,
    model: CuttingModel,
    stiffness: sp.csr_matrix,
    counters: Counters,
    patterns: PatternSolver | None = None,
) -> tuple[TangentStrategy, PatternSolver | None]:
    """The tangent strategy `kind` for a stiffness with no contact yet: the intact one, or one a
    chip's removal rebuilt on the same sparsity pattern (then pass the run's `patterns`, so a
    low-rank tangent keeps the factorisation's analysis)."""
    if Tangent.of(kind) is Tangent.DIRECT:
        return DirectTangent(model, stiffness, counters), None
    if patterns is None:
        patterns = PatternSolver(model.pattern, model.case.linear_solver, model.region.symmetric)
    return LowRankTangent(model, stiffness, counters, patterns), patterns


class Equilibrium:
    """Newton-Raphson at a fixed tool advance for one stiffness (one damage state)."""

    def __init__(
        self,
        model: CuttingModel,
        stiffness: sp.csr_matrix,
        tangent: TangentStrategy,
        counters: Counters,
        force_scale: float = 0.0,
        prestress: np.ndarray | None = None,
        directional: bool = False,
    ):
        """force_scale (N/mm): the smallest force the residual is measured against. 0 before the
        first chip, where the contact force is that scale; after a chip's removal the workpiece
        can be free of the tool, and then only the forces it carried give the residual a scale.
        prestress (n_dof,): the internal force of the continuous closure law's stress offsets
        (`prestress_force`), None without them: the internal force is K u + prestress.
        directional: Newton's line search may take the directional step (`_line_search`); the
        stepper asks for it only to retry an increment that failed down to its smallest step."""
        self.model, self.K, self.tangent, self.counters = model, stiffness, tangent, counters
        self.force_scale, self.prestress, self.directional = force_scale, prestress, directional

    def _replaced(self, **changes) -> Equilibrium:
        """This equilibrium with some of its constructor's arguments replaced."""
        args = dict(
            model=self.model,
            stiffness=self.K,
            tangent=self.tangent,
            counters=self.counters,
            force_scale=self.force_scale,
            prestress=self.prestress,
            directional=self.directional,
        )
        return Equilibrium(**(args | changes))

    def with_directional(self, directional: bool) -> Equilibrium:
        """This equilibrium with the directional line search allowed or not."""
        return self._replaced(directional=directional)

    def on(self, model: CuttingModel) -> Equilibrium:
        """This equilibrium for a model that differs only in what the contact points meet (the
        same stiffness, tangent and contact rows: a chip wedged on the rake face added)."""
        return self._replaced(model=model)

    def damaged(
        self,
        stiffness: sp.csr_matrix,
        change: StiffnessChange | None,
        base_tangent: np.ndarray,
        prestress: np.ndarray | None = None,
    ) -> Equilibrium:
        """This equilibrium with the stiffness changed by `change` (None: the same stiffness) and
        the given prestress."""
        tangent = self.tangent if change is None else self.tangent.damaged(stiffness, change, base_tangent)
        return self._replaced(stiffness=stiffness, tangent=tangent, prestress=prestress)

    def residual(self, u: np.ndarray, base, advance: float) -> Residual:
        """r(u) at tool advance `advance`, friction measured from the converged state `base`."""
        t = time.perf_counter()
        m = self.model
        x = m.slave_points + (m.slave_rows @ u).reshape(-1, 2)
        q = m.contact_query(x, advance)
        slip = x - base.slave_positions - np.array([advance - base.advance, 0.0])
        resp = contact_response(q.gap, q.normal, q.dnormal, slip, base.tangential, m.contact_law)
        f_ext = m.slave_rows.T @ resp.force.ravel()
        r = self.K @ u - f_ext
        if self.prestress is not None:
            r = r + self.prestress
        self.counters.times["contact"] += time.perf_counter() - t
        return Residual(x, resp, r, f_ext, q.part)

    def start(self, base, advance: float, rate: np.ndarray | None) -> np.ndarray:
        """Where Newton starts for the tool at `advance`: base.u, or base.u extrapolated along
        `rate` (du/da) if that has the lower residual. While the tool pushes material of a fixed
        damage state the response is nearly linear in the advance, and from base.u the first
        Newton step, sized for the whole advance at once, can open and close contact points that
        the solution keeps as they were; the line search then creeps through those states
        (measured: rake 5, theta 0, after the first chip, 15-30 iterations an increment from
        base.u, docs/benchmarks.md, "Cutting core"). The residual test refuses an extrapolation
        that starts further from equilibrium in |r|; |r| is no merit function of a contact
        residual (`_line_search`), so a start it prefers can still fail where base.u would have
        converged: the increment is then cut back, as any failed one (no second start)."""
        if rate is None or not advance > base.advance:
            return base.u
        guess = base.u + (advance - base.advance) * rate
        here = float(np.linalg.norm(self.residual(base.u, base, advance).r))
        there = float(np.linalg.norm(self.residual(guess, base, advance).r))
        return guess if there < here else base.u

    def solve(self, base, u0: np.ndarray, advance: float) -> NewtonResult:
        """Full Newton from u0 to a relative residual below case.newton_rtol (at least one
        iteration); if that fails and the contact has friction, again from the solution with a
        softer stick (STICK_CONTINUATION): the result solves the same equations either way. Raises
        the first NewtonFailure if neither gets there. With `directional` the line search may take
        the directional step (`_line_search`; the stepper's last resort for an increment)."""
        try:
            return self._newton(base, u0, advance)
        except NewtonFailure as why:
            law = self.model.contact_law
            if law.mu <= 0.0 or law.alpha_t <= 0.0:
                raise
            softer = replace(law, alpha_t=law.alpha_t / STICK_CONTINUATION)
            eased = self._replaced(model=replace(self.model, contact_law=softer))
            try:
                start = eased._newton(base, u0, advance)
                result = self._newton(base, start.u, advance)
            except NewtonFailure:
                raise why from None
            self.counters.stick_continuations += 1
            return replace(result, iterations=start.iterations + result.iterations)

    def _newton(self, base, u0: np.ndarray, advance: float) -> NewtonResult:
        """Full Newton from u0 to a relative residual below case.newton_rtol (at least one
        iteration); raises NewtonFailure if it does not get there."""
        m, case = self.model, self.model.case
        u = u0.copy()
        floor = max(1e-9 * m.contact_law.alpha_n * m.workpiece.h_fine, self.force_scale)
        res = self.residual(u, base, advance)
        first = None
        for it in range(case.max_newton_iterations + 1):
            norm = float(np.linalg.norm(res.r))
            scale = max(float(np.linalg.norm(res.f_ext)), floor)
            if not np.isfinite(norm):
                raise NewtonFailure(f"non-finite residual at iteration {it}")
            first = norm if first is None else first
            if it > 0 and norm <= case.newton_rtol * scale:
                return NewtonResult(u, res.x, res.response, it, norm / scale, res.part)
            if it == case.max_newton_iterations:
                raise NewtonFailure(f"no convergence in {it} iterations (relative residual {norm / scale:.2e})")
            if it > 3 and norm > 1e6 * max(first, floor):
                raise NewtonFailure(f"diverging at iteration {it} (residual grew {norm / first:.1e} x)")
            t = time.perf_counter()
            du = self.tangent.correction(res.r, res.response)
            self.counters.times["solve"] += time.perf_counter() - t
            self.counters.newton_iterations += 1
            u, res = self._line_search(u, du, res, base, advance, directional=self.directional)
        raise AssertionError("unreachable")

    def _line_search(
        self, u, du, res: Residual, base, advance, max_halvings: int = 12, directional: bool = False
    ) -> tuple[np.ndarray, Residual]:
        """Backtrack along du while the residual does not fall: stick/slip switches can make a
        full Newton step overshoot and cycle. Cheap: a residual costs one matvec and a contact
        query. Down to 1/4096 of the step: with a heavily damaged chip in contact the residual
        can still grow at 1/32 of the Newton step, and Newton then creeps and the stepper cuts
        back (measured: docs/benchmarks.md, "Cutting core").

        If no step length lowers |r|, the least bad trial is taken, or with `directional` the
        step goes to where the residual is orthogonal to du (`_directional_root`; the stepper asks
        for it only where an increment has failed down to its smallest step). |r| is no merit
        function of a contact residual: where contact points open and close within the step, the
        Newton direction need not lower it at any length, and the least bad trial can let Newton
        cycle through the same contact states (measured at theta 90 under a 0.05 mm edge:
        docs/model.md, sec. 6). Where the
        residual is the gradient of an energy (a symmetric stiffness, frictionless or sticking
        contact), du . r(u + s du) is the energy's slope along du, and its root is the energy's
        minimum on that line, which a Newton direction descends to."""
        norm = float(np.linalg.norm(res.r))
        best = None
        full = None
        s = 1.0
        for _ in range(max_halvings + 1):
            trial = u + s * du
            res_s = self.residual(trial, base, advance)
            full = full or (trial, res_s)
            n = float(np.linalg.norm(res_s.r))
            if n <= (1.0 - 1e-4 * s) * norm:
                return trial, res_s
            if best is None or n < best[0]:
                best = (n, trial, res_s)
            s *= 0.5
        step = self._directional_root(u, du, res, full, base, advance) if directional else None
        if step is None:
            return best[1], best[2]
        self.counters.directional_line_searches += 1
        return step

    def _directional_root(
        self, u, du, res: Residual, full: tuple[np.ndarray, Residual], base, advance, max_evaluations: int = 20
    ) -> tuple[np.ndarray, Residual] | None:
        """The step u + s du, 0 < s <= 1, at which g(s) = du . r(u + s du) has fallen to a tenth
        of |g(0)| (Illinois regula falsi on [0, 1]); the full step if g(1) <= 0 still; None if du
        does not descend (g(0) >= 0) or the search does not settle."""
        g0 = float(du @ res.r)
        if not g0 < 0.0:
            return None
        g1 = float(du @ full[1].r)
        if g1 <= 0.0:
            return full
        a, ga, b, gb = 0.0, g0, 1.0, g1
        side = 0
        for _ in range(max_evaluations):
            s = b - gb * (b - a) / (gb - ga)
            trial = u + s * du
            res_s = self.residual(trial, base, advance)
            g = float(du @ res_s.r)
            if not np.isfinite(g):
                return None
            if abs(g) <= 0.1 * -g0:
                return trial, res_s
            # Illinois: halve the weight of the end that stays, so the bracket shrinks from both sides
            if g < 0.0:
                a, ga = s, g
                gb = gb * 0.5 if side == -1 else gb
                side = -1
            else:
                b, gb = s, g
                ga = ga * 0.5 if side == 1 else ga
                side = 1
        return None


@dataclass(frozen=True)
class Increment:
    """A converged increment: its state, and the equilibrium and stiffness the next one starts from."""

    state: State
    equilibrium: Equilibrium
    stiffness: sp.csr_matrix
    iterations: int
    rel_residual: float
    loops: int  # failure checks that changed the state (re-equilibrated unless they only closed cracks: closings_only)
    chip: bool  # the failure model reports a complete chip
    stiffness_damage: DamageState  # the damage `stiffness` is that of (before a completing check)
    response: ContactResponse  # the contact state it converged with
    # for the energy balance (`efgcut.cutting.energy`): the forces of its first equilibrium, before
    # its failure checks (the end of the tool's move) and its stored energy U + U_contact, and the
    # friction it dissipated
    loaded_forces: tuple[float, float] = (0.0, 0.0)
    loaded_energy: float = 0.0
    friction_dissipation: float = 0.0
    closure_release: float = 0.0  # what its checks' closure changes released (energy.closure_release)
    extrapolated: bool = False  # its Newton started from the extrapolation (`Equilibrium.start`)

    def caught_up(self, model: CuttingModel) -> Increment:
        """This increment with its equilibrium and stiffness brought up to its state's damage (the
        check that completes a chip path is not re-equilibrated, so its changes are not in them
        yet), and no chip: for a chip path that cuts nothing off."""
        eq, K = _degraded(
            model, self.equilibrium, self.stiffness, self.stiffness_damage, self.state.damage, self.response
        )
        return replace(self, equilibrium=eq, stiffness=K, chip=False, stiffness_damage=self.state.damage)


def _degraded(
    model: CuttingModel,
    eq: Equilibrium,
    K: sp.csr_matrix,
    old: DamageState,
    new: DamageState,
    response: ContactResponse,
    counters: Counters | None = None,
) -> tuple[Equilibrium, sp.csr_matrix]:
    """eq and K with the stiffness of the points whose damage differs between old and new updated
    (the assembly time counted in counters, if given)."""
    failure = model.failure
    points = failure.changed_points(old, new)
    if points.size == 0:
        return eq, K
    t = time.perf_counter()
    change = stiffness_change(
        model.region, model.pattern, points, failure.point_stiffness(old, points), failure.point_stiffness(new, points)
    )
    prestress = prestress_force(model, new)
    if counters is not None:
        counters.times["assembly"] += time.perf_counter() - t
    # a mode can change without changing the stiffness (separation at a point that has already
    # lost its fibres): then there is nothing to update but the offsets, if any
    if not change.g.size:
        if prestress is None and eq.prestress is None:
            return eq, K
        return eq.damaged(K, None, response.base_tangent(model.contact_law), prestress), K
    K = model.pattern.matrix(K.data + change.data)
    return eq.damaged(K, change, response.base_tangent(model.contact_law), prestress), K


def prestress_force(model: CuttingModel, damage: DamageState) -> np.ndarray | None:
    """(n_dof,) the internal force of the stress offsets of the continuous closure law,
    sum_q w_q B~_q^T sigma_0,q (removed points weigh nothing); None without offsets."""
    closure = closure_offsets(damage)
    stress = None if closure is None else closure.offset_stress()
    return None if stress is None else internal_force(model.region, stress)


def _forces(resp: ContactResponse) -> tuple[float, float]:
    """Cutting force (tool on workpiece along +x) and thrust force (along -y), N/mm."""
    total = resp.force.sum(axis=0)
    return float(total[0]), float(-total[1])


def solve_increment(
    model: CuttingModel,
    base: State,
    eq: Equilibrium,
    K: sp.csr_matrix,
    target: float,
    counters: Counters,
    rate: np.ndarray | None = None,
) -> Increment:
    """Equilibrium at `target` (Newton from `Equilibrium.start`, `rate` the last du/da), then failure
    checks and re-equilibration until nothing changes or the chip is complete; raises NewtonFailure."""
    case, failure = model.case, model.failure
    start = eq.start(base, target, rate)
    sol = eq.solve(base, start, target)
    law = model.contact_law
    loaded = _forces(sol.response)
    loaded_energy = (
        elastic_energy(K, sol.u) + offset_energy(model, sol.u, base.damage) + contact_energy(law, sol.response)
    )
    iterations = sol.iterations
    damage = base.damage
    loops = 0
    closure = 0.0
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
        closure += closure_release(model, sol.u, damage, new)
        quiet = closings_only(failure, damage, new)
        eq, K = _degraded(model, eq, K, damage, new, sol.response, counters)
        damage = new
        if quiet:
            # cracks that close under the continuous law keep the stress: sol is still in
            # equilibrium (with the new tangent), and the next check reads the same field
            continue
        sol = eq.solve(base, sol.u, target)
        iterations += sol.iterations
    resp = sol.response
    state = State(
        advance=target,
        u=sol.u,
        # a chip completed on this converged state: the forces reported are the ones that broke
        # it off, the damage the one that completed it
        damage=new if chip else damage,
        tangential=np.where(resp.status != OPEN, resp.tangential, 0.0),
        slave_positions=sol.x,
        forces=_forces(resp),
        n_active=int((resp.status != OPEN).sum()),
        n_stick=int((resp.status == STICK).sum()),
        n_slip=int((resp.status == SLIP).sum()),
        parts=PartForces.of(resp, sol.part),
    )
    friction = friction_dissipation(law, base.tangential, base.slave_positions, base.advance, sol.x, target, resp)
    return Increment(
        state,
        eq,
        K,
        iterations,
        sol.relative_residual,
        loops,
        chip,
        damage,
        resp,
        loaded,
        loaded_energy,
        friction,
        closure,
        start is not base.u,
    )
