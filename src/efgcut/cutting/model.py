"""Set-up of one cutting case: everything that does not change during the simulation.

The region (shape functions, gradients, quadrature), the intact stiffness with its supports, the
contact collocation points with their interpolation rows, the cutting zone (the cutting-plane
points of the primary criterion, the connectivity graph of the chip test) and the failure model
are built once here.
"""

from __future__ import annotations

import hashlib
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
import scipy.sparse as sp

from ..assembly import Dirichlet, Region, assemble_stiffness, build_region, dirichlet_terms, vector_operator
from ..contact import ContactLaw
from ..discretisation import polygon_areas
from ..material import OrthotropicMaterial, RotatedMaterial
from ..solver import FixedPattern
from ..solver.threads import with_serial_openblas
from .config import CuttingCase, make_case
from .failure import CuttingZone, FailureModel, build_cutting_zone, build_failure
from .geometry import Workpiece, build_workpiece
from .resources import check_resources
from .segment import WedgedSegment
from .tool import RigidTool, ToolQuery

MIN_SUPPORT_SPACINGS = 1.05


class ContactPointKind(IntEnum):
    """Which surface a contact point lies on (CuttingModel.slave_kind)."""

    STEP_FACE = 0  # the face of the uncut layer the tool meets first
    TOP_SURFACE = 1  # the free surface y = H of the uncut layer
    MACHINED_SURFACE = 2  # the surface y = y_cut behind the tip (the clearance face runs over it)
    NEW_SURFACE = 3  # on a surface a removed chip leaves (`efgcut.cutting.chips`)

    @property
    def label(self) -> str:
        return self.name.lower().replace("_", " ")


@dataclass(frozen=True)
class CuttingModel:
    case: CuttingCase
    workpiece: Workpiece
    tool: RigidTool
    region: Region
    material: RotatedMaterial
    D_intact: np.ndarray
    stiffness_intact: sp.csr_matrix
    contact_law: ContactLaw
    slave_points: np.ndarray
    slave_kind: np.ndarray  # (n_slaves,) ContactPointKind values
    slave_rows: sp.csr_matrix
    pattern: FixedPattern
    zone: CuttingZone
    failure: FailureModel
    ip_spacing: np.ndarray  # (n_ip,) size of each integration point's share of its cell, mm
    supports_stiffness: sp.csr_matrix | None = None  # the supports' penalty terms alone
    #: after a chip's removal: (n_slaves,) the integration point each contact point belongs to,
    #: and which of them are on the machined surface (below the cutting plane: see RigidTool.query)
    slave_owner: np.ndarray | None = None
    slave_below: np.ndarray | None = None
    #: after a chip's removal: (n_dof,) the weak springs (N/mm per mm) that hold the nodes the
    #: removed material reached (`chips.ANCHOR_STIFFNESS`), part of the stiffness solved
    anchor_springs: np.ndarray | None = None
    #: with detached_chip = "wedged": the last chip, locked on the rake face, whose crack face the
    #: tool pushes through it until the next chip (`efgcut.cutting.segment`); None otherwise
    segment: WedgedSegment | None = None
    timings: dict = field(default_factory=dict, compare=False)

    @property
    def n_slaves(self) -> int:
        return len(self.slave_points)

    def contact_query(self, x: np.ndarray, advance: float) -> ToolQuery:
        """Gap, normal and tool part of every contact point at its position x (n_slaves, 2), the
        tool advanced to `advance`: against the tool and, where there is one, the chip wedged on
        its rake face (the nearer of the two)."""
        q = self.tool.query(x, advance, self.slave_below)
        return q if self.segment is None else self.segment.merged(q, x, advance)


@with_serial_openblas
def build_model(case: CuttingCase) -> CuttingModel:
    """Everything that does not change during the simulation, in named steps: the workpiece and its
    region, the supports, the tool, the contact points, the sparsity pattern, the cutting zone and
    the failure model. The case is validated again (one made with `model_copy(update=...)` or
    `model_construct` skipped it), and a case too large for this computer is refused, before
    anything is built."""
    case = make_case(**case.model_dump())
    check_resources(case)  # with the estimate and the limit in the message
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    wp = build_workpiece(case)
    timings["geometry"] = time.perf_counter() - t0
    t = time.perf_counter()
    region, reused = _region_for(wp, case)
    if reused:
        timings["region_reused"] = time.perf_counter() - t
    else:
        timings.update({f"region_{k}": v for k, v in region.timings.items()})
    t = time.perf_counter()
    base = OrthotropicMaterial(case.E1, case.E2, case.nu12, case.G12, name="the case's lamina")
    material = base.rotated(case.fibre_angle_deg)
    D0 = material.stiffness()
    K_bc = _supports_stiffness(case, wp, region, base, D0)
    K = (assemble_stiffness(region, D0) + K_bc).tocsr()
    K.sort_indices()
    timings["stiffness"] = time.perf_counter() - t

    t = time.perf_counter()
    tool = _tool(case, wp)
    slave_idx, slave_kind = contact_points(case, wp)
    slave_points = wp.nodes[slave_idx]
    sf = region.shape_functions(slave_points, derivatives=False)
    slave_rows = vector_operator(sf.sparse())
    pattern = _tangent_pattern(region, sf.sparse(), K)
    K = pattern.matrix(pattern.data_of(K))
    zone, failure, ip_spacing = _zone_and_failure(case, wp, region, material, D0)
    timings["contact_failure_setup"] = time.perf_counter() - t
    return CuttingModel(
        case=case,
        workpiece=wp,
        tool=tool,
        region=region,
        material=material,
        D_intact=D0,
        stiffness_intact=K,
        contact_law=_contact_law(case, base),
        slave_points=slave_points,
        slave_kind=slave_kind,
        slave_rows=slave_rows,
        pattern=pattern,
        zone=zone,
        failure=failure,
        ip_spacing=ip_spacing,
        supports_stiffness=K_bc.tocsr(),
        timings=timings,
    )


def _supports_stiffness(
    case: CuttingCase, wp: Workpiece, region: Region, base: OrthotropicMaterial, D0: np.ndarray
) -> sp.spmatrix:
    """The supports' penalty terms: the clamped bottom edge, and with case.supports =
    "clamped-bottom-rollers-sides" rollers on the side edges below the cutting plane."""
    yc, L, tol = wp.y_cut, case.length_mm, wp.boundary_tol
    supports = [Dirichlet("bottom edge y = 0 (clamped)", lambda p, n: np.abs(p[:, 1]) < tol, 0.0, "xy")]
    if case.supports == "clamped-bottom-rollers-sides":
        supports += [
            Dirichlet(
                "left edge x = 0 below the cutting plane",
                lambda p, n: (np.abs(p[:, 0]) < tol) & (p[:, 1] <= yc + tol),
                0.0,
                "x",
            ),
            Dirichlet(
                "right edge x = L below the cutting plane",
                lambda p, n: (np.abs(p[:, 0] - L) < tol) & (p[:, 1] <= yc + tol),
                0.0,
                "x",
            ),
        ]
    K_bc, _ = dirichlet_terms(region, supports, base.stiffness_scale, D=D0, penalty_scale=case.bc_penalty)
    return K_bc


def _tool(case: CuttingCase, wp: Workpiece) -> RigidTool:
    # the machined surface that a removed chip leaves passes under an edge rounded to at least a
    # quarter of the finest cell (chips.py); nothing else sees that radius
    return RigidTool.on_plane(
        case.rake_deg, case.clearance_deg, case.edge_radius_mm, (wp.x_tip, wp.y_cut), passing_radius=0.25 * wp.h_fine
    )


def contact_points(case: CuttingCase, wp: Workpiece) -> tuple[np.ndarray, np.ndarray]:
    """Which nodes are contact points, and their ContactPointKind: the step face; the machined
    surface from fine_behind_mm behind the tip; the top surface as far as the tool can reach it.

    How far that is depends on case.multi_chip: a single chip ends within max_advance_mm, and
    the top surface can meet the rake face up to two depths of cut beyond it; consecutive chips
    cut on through the fine zone, so the top surface has contact points as far as it reaches
    (fine_ahead_mm). A node on two surfaces takes the later kind in that order: step face last."""
    nodes = wp.nodes
    x_top = float(wp.step_x(case.height_mm))
    kinds = np.full(len(nodes), -1)
    kinds[wp.on_machined_surface(nodes) & (nodes[:, 0] >= wp.x_tip - case.fine_behind_mm)] = (
        ContactPointKind.MACHINED_SURFACE
    )
    top_reach = case.fine_ahead_mm if case.multi_chip else case.max_advance_mm + 2 * case.depth_mm
    kinds[wp.on_top(nodes) & (nodes[:, 0] <= x_top + top_reach)] = ContactPointKind.TOP_SURFACE
    kinds[wp.on_step_face(nodes)] = ContactPointKind.STEP_FACE
    idx = np.flatnonzero(kinds >= 0)
    return idx, kinds[idx]


def _tangent_pattern(region: Region, contact_rows: sp.spmatrix, K: sp.csr_matrix) -> FixedPattern:
    """One sparsity pattern for every tangent of the run: the stiffness plus every coupling that a
    contact point can add (the nodes of its support), so factorisations share one analysis.
    Built from absolute values: a coupling that cancels exactly in the intact stiffness (by
    symmetry, e.g. at theta = 0 or 90) reappears once damage breaks the symmetry. A contact block
    couples both components of every node pair in the point's support."""
    nodal = abs(region.grad_x) + abs(region.grad_y) + abs(region.phi)
    phi_s = abs(contact_rows)
    coupled = sp.kron((nodal.T @ nodal + phi_s.T @ phi_s).tocsr(), np.ones((2, 2)), format="csr")
    return FixedPattern(coupled + abs(K))


def _contact_law(case: CuttingCase, base: OrthotropicMaterial) -> ContactLaw:
    # A collocation point carries the traction of a surface patch of about the local spacing h:
    # f = (c E / h) g h, so alpha_n = c E1 (N/mm per mm of penetration, per unit thickness).
    alpha_n = case.contact_penalty * base.E1
    return ContactLaw(alpha_n=alpha_n, alpha_t=alpha_n * case.tangential_ratio, mu=case.friction)


def _zone_and_failure(
    case: CuttingCase, wp: Workpiece, region: Region, material: RotatedMaterial, D0: np.ndarray
) -> tuple[CuttingZone, FailureModel, np.ndarray]:
    """The cutting zone, the failure model the case asks for, and each integration point's spacing."""
    parent = _parent_cells(region, wp)
    extent = wp.cells.corners.max(axis=1) - wp.cells.corners.min(axis=1)
    ip_spacing = extent[parent].max(axis=1) / case.quadrature_order
    # the chip separates on the cutting plane, or with separation = "stagnation-point" at a rounded
    # edge's stagnation point above it, the material below staying to pass under the edge
    # (docs/model.md, sec. 1)
    zone = build_cutting_zone(region, case, wp.x_tip, case.separation_y, wp.h_fine, ip_spacing)
    cell_size = np.sqrt(np.abs(polygon_areas(wp.cells.corners)))[parent]
    return zone, build_failure(case, region, material, D0, zone, cell_size), ip_spacing


# Regions (shape functions, gradients, strain operators: everything that depends only on the
# cloud) of the last few clouds, so that a sweep over fibre angle, friction or strengths at one
# geometry builds each cloud once per worker. Keyed on the nodes and cells themselves, so a
# different cloud can never pick up a stale region. Bounded by count and by bytes (what a region
# holds at the default and a fine cloud: docs/benchmarks.md, "Cutting core").
_REGIONS: OrderedDict[str, Region] = OrderedDict()
REGION_CACHE_SIZE = 2
REGION_CACHE_BYTES = 1.0e9


def clear_region_cache() -> None:
    """Forget the cached regions (the next build_model builds its region anew)."""
    _REGIONS.clear()


def _region_bytes(region: Region) -> int:
    total = 0
    operators = {
        id(m): m
        for m in (
            region.phi,
            region.grad_x,
            region.grad_y,
            region.strain_operator,
            region.test_strain_operator,
        )
    }
    for m in operators.values():
        total += m.data.nbytes + m.indices.nbytes + m.indptr.nbytes
    return total


def _region_for(wp: Workpiece, case: CuttingCase) -> tuple[Region, bool]:
    # On this cell-centred cloud the neighbours of a node sit exactly one spacing away: at d_max = 1
    # their weights would vanish and A(x) at a node would be singular, so supports are at least
    # 1.05 spacings. Larger d_max keep their size: a margin there only adds nodes with near-zero
    # weight at the support's edge, which widens the stiffness and slows every factorisation
    # (measured: docs/benchmarks.md, "Cutting core").
    margin = max(1.0, MIN_SUPPORT_SPACINGS / case.d_max)
    params = (case.d_max, case.weight, case.support, case.integration, case.quadrature_order, margin)
    digest = hashlib.sha1(repr(params).encode())
    for array in (wp.nodes, wp.cells.vertices, wp.cells.quads):
        digest.update(np.ascontiguousarray(array).tobytes())
    key = digest.hexdigest()
    if key in _REGIONS:
        _REGIONS.move_to_end(key)
        return _REGIONS[key], True
    region = build_region(
        wp.nodes,
        wp.cells,
        case.d_max,
        case.weight,
        case.support,
        case.integration,
        case.quadrature_order,
        support_margin=margin,
    )
    _REGIONS[key] = region
    while _REGIONS and (
        len(_REGIONS) > REGION_CACHE_SIZE or sum(map(_region_bytes, _REGIONS.values())) > REGION_CACHE_BYTES
    ):
        _REGIONS.popitem(last=False)
    return region, False


def _parent_cells(region: Region, wp: Workpiece) -> np.ndarray:
    """Background cell of every integration point (Gauss points are generated cell by cell)."""
    per_cell = region.n_points // wp.cells.n_cells
    return np.repeat(np.arange(wp.cells.n_cells), per_cell)
