"""Consecutive chips: which material a completed chip consists of, and its removal from the model.

When the failure model reports a complete chip, the chip is found on the connectivity graph of
the chip zone, in the uncut layer (above the cutting plane), from the failure path that links the
tool tip to the free surface (`chip_points`). Under the symmetric law, whose broken material no
longer carries compression, the chip is the whole path, whatever part of the layer it cuts off
from the rest, and the layer material the tool has passed through (whose undeformed place it
occupies); under the paper's instant degradation that path is a wide zone rather than a line (how
far ahead of the tip it reaches: docs/benchmarks.md, "Cutting core"). Under the unilateral law the
chip is the material on the tool's side of the path, the separation closed at the crack's root by
the tool and the tip's neighbourhood, with the path itself, a smeared crack's band, split along
its middle: its far half stays with the workpiece as broken material that still carries
compression, settled: the next chip's test does not count it.

Removing the chip (`remove_chip`) is done on the fixed cloud rather than by deleting nodes:

- the chip's integration points get zero weight: they drop out of the stiffness (reassembled
  from the remaining points at their current damage), of the nonlocal averages and of every later
  failure check, and their failure state is frozen;
- a piece of material the removal leaves held by nothing (points whose nodes no remaining point
  shares with the supported body, `held_by_nothing`) leaves with the chip: the chip is found on
  the graph of nearby integration points, the stiffness couples nodes, and a piece the former
  leaves behind would be a rigid body in the latter;
- its contact points go, and the new free surfaces (the crack face that is the next step, the
  machined surface under the chip) get new contact points, halfway between a removed and a
  remaining integration point (with `machined_surface = "separation"`, those on the machined
  surface where the line between the two crosses the separation height); those on the
  machined surface see the edge rounded to at least a quarter of the finest cell (material
  below the cutting plane passes under the edge: a sharp tip's rake face would otherwise catch a
  surface point at the tip's own height and push it along, which no increment gets past);
- nodes whose shape function is below MIN_NODE_SHARE (2 %) at every remaining integration point
  hold almost nothing and are pinned (u = 0, a diagonal entry, their columns taken out of the
  strain operators, so no later damage update couples them again); nodes inside the chip whose
  supports still reach remaining material stay, as parameters of the remaining field, exactly as
  nodes at any EFG free boundary have supports that reach out of the body.

The shape functions of the remaining points are therefore unchanged, and none needs rebuilding:
rebuilding them without the chip's nodes would leave the points on the new, irregular surface
with nodes on one side only, where the moment matrix of a d_max = 1.5 cloud goes singular. There
is no coupling across the crack because there is nothing left across it, no spurious stiffness
because the chip's points carry none, and no singular stiffness because every remaining degree
of freedom is either supported by remaining points or pinned.

`cut_chip` is what the stepper calls: the removal, and the remaining workpiece re-equilibrated at
the same advance without the chip.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..assembly import assemble_stiffness, displacement_gradients, vector_operator
from ..errors import SingularMomentMatrixError, SolverError
from ..material import SEPARATION
from ..shape.mls import shape_functions
from ..solver import PatternSolver
from .equilibrium import (
    Counters,
    Equilibrium,
    Increment,
    NewtonFailure,
    State,
    Tangent,
    initial_tangent,
    prestress_force,
    solve_increment,
)
from .failure import ChipMasks, DamageState
from .model import ContactPointKind, CuttingModel
from .segment import WedgeAngle, wedged_segment


@dataclass(frozen=True)
class ChipRecord:
    """One completed chip."""

    index: int  # 1, 2, ...
    advance_mm: float  # tool advance at which it completed
    area_mm2: float  # material removed with it, mm^2 per mm of thickness
    points: int  # integration points removed with it
    cutting_force: float  # forces that completed it, N/mm
    thrust_force: float
    peak_cutting_force: float  # largest forces while it formed (since the previous chip), N/mm
    peak_thrust_force: float
    # how far the chip's material had moved beyond small strain when it completed
    # (`SmallStrainCheck`); None where not measured
    small_strain: SmallStrainCheck | None = None
    # detached_chip = "wedged": the angle (deg) between the rake face and the chip's crack face,
    # and whether the wedge locked (the chip stayed on the rake face until the next); None where
    # not measured
    wedge_angle_deg: float | None = None
    wedged: bool | None = None

    def as_dict(self) -> dict:
        return {
            "chip": self.index,
            "advance_mm": self.advance_mm,
            "area_mm2": self.area_mm2,
            "points": self.points,
            "cutting_force": self.cutting_force,
            "thrust_force": self.thrust_force,
            "peak_cutting_force": self.peak_cutting_force,
            "peak_thrust_force": self.peak_thrust_force,
            **(self.small_strain.as_dict() if self.small_strain is not None else {}),
            **({"wedge_angle_deg": self.wedge_angle_deg, "wedged": self.wedged} if self.wedged is not None else {}),
        }


@dataclass(frozen=True)
class SmallStrainCheck:
    """Whether small strain still describes a chip's material when it completes. The model is
    linear (small strain): it holds while the rotations are small and the quadratic part of the
    Green-Lagrange strain, 1/2 grad(u)^T grad(u), is small against the linear strain it uses. Over
    the chip's integration points: the 95th percentile and the largest rotation (rad), and the
    95th percentile of that quadratic part over the linear strain (largest components of each).
    The largest values sit at the tool tip, where the field is singular; the percentiles say how
    much of the chip is affected."""

    rotation_p95_rad: float
    rotation_max_rad: float
    finite_strain_ratio_p95: float

    @classmethod
    def of(cls, region, u: np.ndarray, points: np.ndarray) -> SmallStrainCheck | None:
        """The check over `points` ((n_ip,) bool) of the field u; None for no points."""
        if not points.any():
            return None
        G = displacement_gradients(region, u)[points]
        rotation = np.abs(0.5 * (G[:, 1, 0] - G[:, 0, 1]))
        linear = 0.5 * (G + G.transpose(0, 2, 1))
        quadratic = 0.5 * np.einsum("nki,nkj->nij", G, G)
        size = np.abs(linear).reshape(len(G), -1).max(axis=1)
        ratio = np.abs(quadratic).reshape(len(G), -1).max(axis=1) / np.maximum(size, 1e-300)
        return cls(float(np.quantile(rotation, 0.95)), float(rotation.max()), float(np.quantile(ratio, 0.95)))

    def as_dict(self) -> dict:
        return {
            "rotation_p95_rad": self.rotation_p95_rad,
            "rotation_max_rad": self.rotation_max_rad,
            "finite_strain_ratio_p95": self.finite_strain_ratio_p95,
        }


def chip_points(model: CuttingModel, damage: DamageState, advance: float) -> np.ndarray:
    """(n_ip,) the integration points a completed chip consists of (none if nothing links the tip
    to the surface): in the uncut layer, the material on the tool's side of the failure path that
    links the tool tip to the free surface.

    - The path: the broken points of the components (through broken and near-tip points) that
      link the tip to the surface.
    - The tool's side: what the path, the tool and the tip's neighbourhood cut off from the rest
      of the layer (the part that reaches the far end of the fine zone). The tool and the tip's
      neighbourhood close the separation at the crack's root: without them a part the path cuts
      off stays linked to the rest through points pushed into the tool or round the edge.
    - The path itself is a band a few nonlocal lengths wide (a smeared crack), and the crack it
      stands for runs along its middle (`split_band`): the half nearer the tool leaves, the far
      half stays with the workpiece as broken material that still carries compression, and
      becomes the next chip's settled failure.
    - Material the tool has passed through leaves (`swept_points`); the intact points next to the
      tip that are not inside the tool stay: they are the root of the crack, below it.

    That is the chip under the unilateral law. Under the symmetric law, whose broken material no
    longer carries compression, the whole path leaves with what it alone cuts off
    (`_whole_band_chip`, the earlier definition, which the default's measured forces are of).
    """
    zone, region, case = model.zone, model.region, model.case
    ip = region.points
    removed = damage.chips.removed if damage.chips.removed is not None else np.zeros(region.n_points, bool)
    layer = zone.chip_zone & (ip[:, 1] > zone.y_cut) & ~removed
    near = zone.near_tip(ip, advance)
    broken = model.failure.broken(damage)
    separated = (damage.modes & SEPARATION) > 0
    labels = zone.graph.components(layer & (broken | near))
    linked = np.intersect1d(labels[layer & (near | separated)], labels[layer & zone.top_points])
    # the broken points of the components that link the tip to the surface (the near-tip points
    # only connect them: intact ones leave only if the path cuts them off)
    path = np.isin(labels, linked[linked >= 0]) & layer & broken
    if not path.any():
        return path
    if case.degradation_law != "unilateral":
        return _whole_band_chip(model, layer, path, advance)
    swept = layer & swept_points(model, advance)
    free = layer & ~path & ~swept & ~near
    rest = _rest_of_layer(model, free)
    if rest is None:
        return path | swept
    cut_off = free & ~rest
    keep = split_band(ip, path, rest, cut_off | swept, model.tool.query(ip, advance).gap)
    return (path & ~keep) | cut_off | swept


def _whole_band_chip(model: CuttingModel, layer: np.ndarray, path: np.ndarray, advance: float) -> np.ndarray:
    """The chip under the symmetric law, whose broken material has lost its stiffness in
    compression too and cannot stay in the tool's way: the whole path, and what it alone cuts off
    from the rest of the layer."""
    free = layer & ~path
    rest = _rest_of_layer(model, free)
    if rest is None:
        return path | (layer & swept_points(model, advance))
    return layer & (~rest | swept_points(model, advance))


def _rest_of_layer(model: CuttingModel, free: np.ndarray) -> np.ndarray | None:
    """(n_ip,) the free points (a mask) linked through free points to the far end of the fine
    zone: the rest of the layer, which a chip leaves behind; None if no free point is that far
    (the far end of the layer is broken too, and nothing tells the rest from a cut-off part)."""
    zone, ip = model.zone, model.region.points
    far = free & (ip[:, 0] > zone.x_tip + model.case.fine_ahead_mm - 3.0 * zone.h_fine)
    if not far.any():
        return None
    labels = zone.graph.components(free)
    return np.isin(labels, np.unique(labels[far])) & free


def split_band(
    points: np.ndarray, band: np.ndarray, beyond: np.ndarray, behind: np.ndarray, tool_gap: np.ndarray
) -> np.ndarray:
    """(n,) the band's points that lie nearer the material beyond it than the tool's side of it
    (the points behind it and the tool, tool_gap (n,) their distance from the tool, mm): the half
    of a smeared crack's band across its middle from the tool. All masks (n,) bool."""
    out = np.zeros(len(points), bool)
    idx = np.flatnonzero(band)
    if not beyond.any() or idx.size == 0:
        return out
    to_beyond = cKDTree(points[beyond]).query(points[idx])[0]
    to_behind = np.maximum(tool_gap[idx], 0.0)
    if behind.any():
        to_behind = np.minimum(to_behind, cKDTree(points[behind]).query(points[idx])[0])
    out[idx] = to_beyond < to_behind
    return out


def swept_points(model: CuttingModel, advance: float) -> np.ndarray:
    """(n_ip,) the integration points whose undeformed place the tool now occupies: material the
    tool has passed through cannot stay with the workpiece (unloaded, it would spring back into
    the tool), so it goes with the chip."""
    return model.tool.query(model.region.points, advance).gap < 0


@dataclass(frozen=True)
class Removal:
    """The model, state and stiffness after a chip's removal."""

    model: CuttingModel
    u: np.ndarray
    damage: DamageState
    stiffness: sp.csr_matrix
    kept_slaves: np.ndarray  # indices into the old contact points of those that stay
    pinned_nodes: np.ndarray  # (n_nodes,) bool
    area_mm2: float
    points: int
    loose_points: int = 0  # of which: points of a piece the chip left held by nothing (`held_by_nothing`)


#: A node whose shape function is below this at every remaining integration point is pinned: it
#: holds almost nothing, and its stiffness (of the order of the square of that share) would make
#: the matrix nearly singular.
MIN_NODE_SHARE = 0.02
#: Contact points lean only on nodes whose share is at least this (below the least share of a node
#: in an intact cloud: docs/benchmarks.md, "Cutting core"): a node the chip cut almost off is
#: soft, and a contact force on it moves it far enough in one Newton step to drive its contact
#: point deep into the tool.
CONTACT_NODE_SHARE = 0.2
#: Nodes whose supports reach removed material hang on weak springs to their undeformed place, of
#: this fraction of the stiffness's median diagonal: a node that still reaches remaining material,
#: but fewer remaining points than its degrees of freedom need, would otherwise span a zero-energy
#: mode (measured: 1,200 nodes, theta 90, four exact zero eigenvalues after the second chip, and a
#: factorisation that fails). At 1e-6 a node moved by 10 um carries 5e-4 N/mm; the residual and
#: the tangent both include the springs, so the equilibrium is exact for the stiffness solved.
ANCHOR_STIFFNESS = 1e-6


def node_share(region, removed: np.ndarray) -> np.ndarray:
    """(n_nodes,) the largest value of each node's shape function at a remaining integration point."""
    phi = region.phi[np.flatnonzero(~removed)]
    return np.asarray(abs(phi).max(axis=0).todense()).ravel()


def active_nodes(region, removed: np.ndarray) -> np.ndarray:
    """(n_nodes,) whether a node still carries a share of the remaining material: its shape
    function reaches MIN_NODE_SHARE at a remaining integration point."""
    return node_share(region, removed) >= MIN_NODE_SHARE


def supported_nodes(supports_stiffness: sp.spmatrix) -> np.ndarray:
    """(n_nodes,) bool: the nodes the supports' penalty terms hold in x or y."""
    return np.abs(supports_stiffness.diagonal()).reshape(-1, 2).max(axis=1) > 0


def held_by_nothing(region, removed: np.ndarray, anchored: np.ndarray) -> np.ndarray:
    """(n_ip,) the remaining integration points of pieces that nothing holds once `removed` is
    gone: a rigid body whose stiffness is singular. The remaining points couple the nodes they
    share (through their shape functions, on the nodes that stay active); a connected part of
    those nodes without an `anchored` node ((n_nodes,) bool: one the supports hold) is such a piece.
    The chip's path is found on the graph of nearby integration points, which can leave a few
    points beside the chip whose nodes nothing else shares (the kept half of a band at the free
    surface, say)."""
    out = np.zeros(region.n_points, bool)
    keep = np.flatnonzero(~removed)
    active = np.flatnonzero(active_nodes(region, removed))
    if not anchored[active].any():
        return out  # nothing to tell a held piece by
    coupled = (region.phi[keep][:, active] != 0).astype(np.int8).tocsr()
    _, labels = connected_components(coupled.T @ coupled, directed=False)
    held = np.isin(labels, np.unique(labels[anchored[active]]))
    loose = coupled @ (~held).astype(np.int8) > 0
    out[keep[loose]] = True
    return out


def remove_chip(
    model: CuttingModel,
    u: np.ndarray,
    damage: DamageState,
    K: sp.csr_matrix,
    chip: np.ndarray,
    advance: float,
) -> Removal:
    """Take the chip's points (chip: (n_ip,) bool) out of the model; see the module docstring.
    damage: the state that completed the chip (its stiffness is assembled anew; K gives only the
    pattern)."""
    region = model.region
    before = damage.chips.removed if damage.chips.removed is not None else np.zeros(region.n_points, bool)
    newly = chip & ~before
    loose = np.zeros(region.n_points, bool)
    if model.supports_stiffness is not None:
        # what nothing holds any more leaves with the chip: it would make the stiffness singular
        loose = held_by_nothing(region, before | newly, supported_nodes(model.supports_stiffness))
        newly |= loose
    points = np.flatnonzero(newly)
    area = float(region.weights[points].sum())
    removed = before | newly
    share = node_share(region, removed)
    active = share >= MIN_NODE_SHARE
    pinned_dof = np.repeat(~active, 2)
    # the pinned nodes' columns leave the strain operators, so that neither this assembly nor any
    # later damage update couples them again
    keep = sp.diags((~pinned_dof).astype(float))
    B = (region.strain_operator @ keep).tocsr()
    B_test = B if region.symmetric else (region.test_strain_operator @ keep).tocsr()
    new_region = replace(
        region, weights=np.where(removed, 0.0, region.weights), strain_operator=B, test_strain_operator=B_test
    )
    # Reassembled rather than the chip's share subtracted: subtraction leaves round-off of both
    # signs on the degrees of freedom the chip alone supported, which makes the matrix indefinite.
    K_elastic = assemble_stiffness(new_region, model.failure.point_stiffness(damage))
    data = model.pattern.data_of((K_elastic + model.supports_stiffness).tocsr())
    rows = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
    cols = K.indices
    coupled = pinned_dof[rows] | pinned_dof[cols]
    diagonal = rows == cols
    scale = float(np.median(np.abs(data[diagonal & ~coupled])))
    data = np.where(coupled, 0.0, data)
    data = np.where(coupled & diagonal, scale, data)
    # the weak springs of the nodes the removed material reached (the pinned ones have their own)
    reached = np.repeat(np.asarray(abs(region.phi[np.flatnonzero(removed)]).sum(axis=0)).ravel() > 0, 2)
    anchors = np.where(reached & ~pinned_dof, ANCHOR_STIFFNESS * scale, 0.0)
    data = np.where(diagonal, data + anchors[rows], data)
    stiffness = model.pattern.matrix(data)
    u = np.where(pinned_dof, 0.0, u)

    slaves, kept = _contact_points_after(model, newly, removed, share >= CONTACT_NODE_SHARE, advance)
    settled = _settled(model, damage, removed)
    new_damage = replace(damage, chips=ChipMasks(removed, settled))
    new_model = replace(
        model,
        region=new_region,
        failure=model.failure.rebuilt(new_region),
        anchor_springs=anchors,
        segment=None,  # an earlier chip wedged on the rake face is pushed off by this one
        **slaves,
    )
    return Removal(new_model, u, new_damage, stiffness, kept, ~active, area, int(points.size), int(loose.sum()))


def _contact_points_after(
    model: CuttingModel, newly: np.ndarray, removed: np.ndarray, strong: np.ndarray, advance: float
) -> tuple[dict, np.ndarray]:
    """The contact points after a removal (the CuttingModel fields slave_*), and the indices of the
    old ones that stay: those off the chip stay; new ones go on the surfaces it leaves, each owned
    by the remaining integration point it lies next to; all lean on the `strong` nodes only."""
    region, zone = model.region, model.zone
    owner = model.slave_owner if model.slave_owner is not None else nearest_points(region, model.slave_points)
    kept = np.flatnonzero(~removed[owner])
    y_sep = zone.y_cut if model.case.machined_surface == "separation" else None
    surface, surface_owner = _new_surface_points(
        zone.graph.adjacency, region.points, newly, removed, zone.h_fine, y_sep
    )
    # none where the tool has passed through (the material there has left with the chip)
    outside = model.tool.query(surface, advance).gap >= 0
    surface, surface_owner = surface[outside], surface_owner[outside]
    new_rows, covered = _rows_on_nodes(region, surface, strong)
    surface, surface_owner = surface[covered], surface_owner[covered]
    old_rows, covered = _rows_on_nodes(region, model.slave_points[kept], strong)
    kept = kept[covered]
    below = model.slave_below if model.slave_below is not None else np.zeros(model.n_slaves, bool)
    new_kind = np.full(len(surface), int(ContactPointKind.NEW_SURFACE))
    fields = {
        "slave_points": np.vstack([model.slave_points[kept], surface]),
        "slave_kind": np.concatenate([model.slave_kind[kept], new_kind]),
        "slave_rows": vector_operator(sp.vstack([old_rows, new_rows]).tocsr()),
        "slave_owner": np.concatenate([owner[kept], surface_owner]),
        "slave_below": np.concatenate([below[kept], region.points[surface_owner, 1] < zone.y_cut]),
    }
    return fields, kept


def _settled(model: CuttingModel, damage: DamageState, removed: np.ndarray) -> np.ndarray:
    """Broken points the removal left behind (and those settled before), which the next chip's
    test does not count: those next to the removed ones, the new surfaces' failure, and under the
    unilateral law every broken point linked to them through broken points (the far half of the
    band the chip split along, `chip_points`), so that the next chip needs failure of its own."""
    graph = model.zone.graph
    left = model.failure.broken(damage) & ~removed
    near = removed.astype(float)
    for _ in range(2):
        near = near + graph.adjacency @ near
    settled = left & (near > 0)
    if model.case.degradation_law == "unilateral":
        labels = graph.components(left)
        settled = np.isin(labels, np.unique(labels[settled])) & left
    if damage.chips.settled is not None:
        settled |= damage.chips.settled & ~removed
    return settled


def nearest_points(region, points: np.ndarray) -> np.ndarray:
    """(n,) the integration point nearest each point (which a contact point belongs to)."""
    return cKDTree(region.points).query(points)[1]


def _new_surface_points(adjacency, points, newly, removed, h_fine, y_sep=None) -> tuple[np.ndarray, np.ndarray]:
    """Contact points on the surfaces a chip leaves: on the graph's edges from a newly removed to
    a remaining point, thinned to about one per half finest cell; and the remaining point of each
    edge (the point it belongs to). Each point lies at the edge's midpoint, or, given a
    separation height y_sep (mm), where an edge crosses it from above: the machined surface then
    lies where the chip separates, not where the rows of integration points happen to fall (at
    their midpoints it lies up to half a row spacing off, and the depth a rounded edge presses
    follows the cloud: docs/model.md, sec. 5.6); crack faces keep their midpoints."""
    A = adjacency.tocoo()
    across = newly[A.row] & ~removed[A.col]
    top, low = points[A.row[across]], points[A.col[across]]
    mid = 0.5 * (top + low)
    if y_sep is not None:
        crossing = (top[:, 1] > y_sep) & (low[:, 1] <= y_sep)
        top, low = top[crossing], low[crossing]
        t = (top[:, 1] - y_sep) / (top[:, 1] - low[:, 1])
        mid[crossing] = top + t[:, None] * (low - top)
    if len(mid) == 0:
        return np.zeros((0, 2)), np.zeros(0, np.int64)
    key = np.floor(mid / (0.5 * h_fine)).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    return mid[first], A.col[across][first]


def _rows_on_nodes(region, points: np.ndarray, nodes: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """(n, n_nodes) MLS shape functions at points from the given nodes only (a mask: those with
    at least CONTACT_NODE_SHARE), and which points have them: a point that too few of them cover
    (at the edge of a removed chip) is no contact point any more."""
    n = len(points)
    if n == 0:
        return sp.csr_matrix((0, region.n_nodes)), np.zeros(0, bool)
    idx = np.flatnonzero(nodes)

    def rows(p):
        sf = shape_functions(p, region.nodes[idx], region.radii[idx], region.weight, region.support, False)
        local = sf.sparse().tocoo()
        return sp.csr_matrix((local.data, (local.row, idx[local.col])), shape=(len(p), region.n_nodes))

    try:
        return rows(points), np.ones(n, bool)
    except SingularMomentMatrixError:
        covered = np.zeros(n, bool)
        parts = []
        for k in range(n):
            try:
                parts.append(rows(points[k : k + 1]))
                covered[k] = True
            except SingularMomentMatrixError:
                pass
        return (sp.vstack(parts).tocsr() if parts else sp.csr_matrix((0, region.n_nodes))), covered


@dataclass(frozen=True)
class ChipCut:
    """A chip removed (`removal`, whose model the cut goes on with) and the remaining workpiece
    re-equilibrated at the same advance (`increment`), or why it did not come to equilibrium
    (`error`; then the cut ends with the state before the removal)."""

    removal: Removal
    increment: Increment | None
    error: NewtonFailure | SolverError | None = None
    #: with detached_chip = "wedged": the wedge the chip made with the rake face (None if not
    #: measured); whether it locked is whether removal.model.segment is set
    wedge: WedgeAngle | None = None


def cut_chip(
    model: CuttingModel,
    state: State,
    stiffness: sp.csr_matrix,
    chip: np.ndarray,
    tangent: Tangent | str,
    patterns: PatternSolver | None,
    counters: Counters,
    force_scale: float,
) -> ChipCut:
    """Remove the chip (chip: (n_ip,) bool, from `chip_points`) that `state` completed, and
    re-equilibrate what remains with a fresh tangent of the run's strategy. force_scale (N/mm):
    the force the residual is measured against from here on (see Equilibrium)."""
    t = time.perf_counter()
    removal = remove_chip(model, state.u, state.damage, stiffness, chip, state.advance)
    new = removal.model
    kept = removal.kept_slaves
    base = replace(
        state,
        u=removal.u,
        damage=removal.damage,
        tangential=np.concatenate([state.tangential[kept], np.zeros(new.n_slaves - len(kept))]),
        # from the rows and field the contact points have now (pinned nodes take no part)
        slave_positions=new.slave_points + (new.slave_rows @ removal.u).reshape(-1, 2),
    )
    counters.times["assembly"] += time.perf_counter() - t
    try:
        # a stiffness the removal left singular (a piece held by nothing) fails its factorisation:
        # like a solve that does not converge, it ends the cut with what has converged
        strategy = initial_tangent(tangent, new, removal.stiffness, counters, patterns)[0]
        eq = Equilibrium(new, removal.stiffness, strategy, counters, force_scale, prestress_force(new, removal.damage))
        inc = _re_equilibrated(new, base, eq, removal.stiffness, state.advance, counters)
    except (NewtonFailure, SolverError) as why:
        return ChipCut(removal, None, why)
    if new.case.detached_chip != "wedged":
        return ChipCut(removal, inc)
    # The chip's fracture releases the load first, as without the segment; the segment then sits
    # on the crack face where it sprang back to (every gap zero: the state stays in equilibrium),
    # and the tool's next moves press it in. Placed on the face before the spring-back instead,
    # it would take the whole released load at once: Newton then chattered between open and
    # closed points of the face (measured: theta 15, 4,000 nodes, no convergence in 30 iterations
    # right after the removal).
    segment, wedge = _segment_of(new, inc.state.slave_positions, len(kept), state.advance)
    if segment is None:
        return ChipCut(removal, inc, wedge=wedge)
    held = replace(new, segment=segment)
    inc = replace(inc, equilibrium=inc.equilibrium.on(held))
    return ChipCut(replace(removal, model=held), inc, wedge=wedge)


def _re_equilibrated(model, base, eq: Equilibrium, K, advance: float, counters: Counters) -> Increment:
    """The workpiece without the chip in equilibrium at the same advance: with the least-|r| line
    search, and if that fails with the directional one, the stepper's last resort for an
    increment too (there is no smaller step to cut back to here). Raises the first failure."""
    try:
        return solve_increment(model, base, eq, K, advance, counters)
    except NewtonFailure as why:
        try:
            inc = solve_increment(model, base, eq.with_directional(True), K, advance, counters)
        except (NewtonFailure, SolverError):
            raise why from None
    counters.directional_rescues += 1
    return replace(inc, equilibrium=inc.equilibrium.with_directional(False))


def _segment_of(model: CuttingModel, positions: np.ndarray, first_new: int, advance: float):
    """The chip just removed as a segment wedged on the rake face (`efgcut.cutting.segment`), and
    its wedge angle: its crack face is the contact points the removal added (from index
    first_new on) that belong to material above the separation, at their positions
    (n_slaves, 2) now. Those whose material lies below it are the chip's underside (and the
    machined surface), over which a translating segment slides: they stay with the tool alone."""
    new = np.arange(first_new, model.n_slaves)
    owners = model.region.points[model.slave_owner[new]]
    above = owners[:, 1] >= model.zone.y_cut
    new, owners = new[above], owners[above]
    hint = owners - model.slave_points[new]
    return wedged_segment(model.tool, new, positions[new], hint, advance, model.case.friction)
