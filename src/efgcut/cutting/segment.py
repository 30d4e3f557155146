"""A detached chip that stays wedged between the rake face and the crack face it left.

When a chip completes, the segment it cuts off lies between two faces: the tool's rake face,
which moves, and the crack face of the workpiece, which does not. As the tool advances the two
close on it like the jaws of a vice. A rigid wedge of angle beta between two faces, each with
Coulomb friction mu (friction angle phi = atan mu), is squeezed out only if beta > 2 phi, that is
if mu < tan(beta / 2); otherwise it locks (the self-locking condition of a wedge, e.g. Meriam and
Kraige, Engineering Mechanics: Statics, the chapter on wedges). A locked segment cannot move
relative to either face, so the tool pushes the crack face through it: until the next chip
completes, the segment is a rigid extension of the tool.

`WedgedSegment` is that extension: the segment's face on the crack, as the contact points the
chip's removal put on the crack face, each with the place it had on the segment when the chip
completed and the face's outward normal there, moved with the tool. With detached_chip =
"wedged" a chip whose measured wedge angle locks stays (`wedged_segment`); one that does not is
removed as with "leaves". Both faces take the case's friction coefficient: the tool-chip value
for the rake face, and, for want of a separate one, the same for the crack face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .tool import RigidTool, ToolPart, ToolQuery

#: a crack face whose points spread over less than this (mm, rms) has no direction to measure
MIN_FACE_LENGTH_MM = 1e-6
#: neighbours (the point itself included) whose positions give a crack-face point its normal: six
#: on each side, about three finest cells (the face's contact points are thinned to one per half
#: cell). With three on each side the normals of a jagged face differed so much from point to
#: point that Newton cycled between open, stuck and slipping points of it (theta 15, 4,000 nodes,
#: the cut stopped at 5.5 um); with six it went on.
NORMAL_NEIGHBOURS = 13


@dataclass(frozen=True)
class WedgeAngle:
    """The wedge a detached chip makes: the angle (deg) between the rake face and the crack face
    it left (the principal direction of the face's forward-facing contact points), and whether
    it locks under friction coefficient mu (mu >= tan(beta / 2))."""

    beta_deg: float
    mu: float

    @property
    def locks(self) -> bool:
        return bool(self.mu >= np.tan(0.5 * np.deg2rad(self.beta_deg)))


@dataclass(frozen=True)
class WedgedSegment:
    """The crack face of a detached chip held on the rake face, moving with the tool.

    slaves: (n,) indices of the contact points on the crack face; anchor (n, 2): where each
    touched the segment when the chip completed, at tool advance `advance_mm`; normal (n, 2): the
    segment's outward unit normal there (into the workpiece)."""

    slaves: np.ndarray
    anchor: np.ndarray
    normal: np.ndarray
    advance_mm: float
    wedge: WedgeAngle

    def gap(self, points: np.ndarray, advance: float) -> np.ndarray:
        """(n,) signed distance (mm, < 0 inside the segment) of the crack-face contact points at
        (n, 2) `points` from the segment's face, the tool advanced to `advance`: the face is flat
        at each point, which holds while a point slides along it by less than the face's
        curvature radius."""
        moved = self.anchor + np.array([advance - self.advance_mm, 0.0])
        return np.einsum("ni,ni->n", points - moved, self.normal)

    def merged(self, query: ToolQuery, x: np.ndarray, advance: float) -> ToolQuery:
        """The tool's query of every contact point (x: (n_slaves, 2) their positions) with the
        segment added: a crack-face point nearer the segment's face than the tool takes the
        segment's gap and normal, and its part is ToolPart.SEGMENT."""
        gap = self.gap(x[self.slaves], advance)
        nearer = gap < query.gap[self.slaves]
        idx = self.slaves[nearer]
        if idx.size == 0:
            return query
        out = ToolQuery(query.gap.copy(), query.normal.copy(), query.dnormal.copy(), query.part.copy())
        out.gap[idx] = gap[nearer]
        out.normal[idx] = self.normal[nearer]
        out.dnormal[idx] = 0.0
        out.part[idx] = ToolPart.SEGMENT
        return out


def face_normals(points: np.ndarray, inward_hint: np.ndarray) -> np.ndarray:
    """(n, 2) unit normals of a curve sampled at (n, 2) points (at least 2): the direction of
    least spread of each point's nearest NORMAL_NEIGHBOURS (all n if fewer: one straight fit),
    turned to agree with inward_hint (n, 2), a rough direction to the side the normal should
    point to."""
    k = min(NORMAL_NEIGHBOURS, len(points))
    _, idx = cKDTree(points).query(points, k=k)
    near = points[idx] - points[idx].mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", near, near)
    _, vectors = np.linalg.eigh(cov)
    normal = vectors[:, :, 0]
    flip = np.einsum("ni,ni->n", normal, inward_hint) < 0
    return np.where(flip[:, None], -normal, normal)


def wedge_angle(tool: RigidTool, points: np.ndarray, normal: np.ndarray, mu: float) -> WedgeAngle | None:
    """The wedge a chip makes with the rake face, from its crack face's contact points (n, 2) and
    outward normals (n, 2): the angle between the rake face, upwards, and the principal direction
    of the face's points that face the tool's motion (normal with a +x component), upwards. None
    if fewer than 3 do."""
    forward = normal[:, 0] > 0
    if forward.sum() < 3:
        return None
    p = points[forward] - points[forward].mean(axis=0)
    spread, vectors = np.linalg.eigh(p.T @ p)
    if spread[-1] <= (MIN_FACE_LENGTH_MM**2) * forward.sum():
        return None  # the points coincide: no direction to measure
    direction = vectors[:, -1] if vectors[1, -1] >= 0 else -vectors[:, -1]
    beta = np.degrees(np.arccos(np.clip(direction @ tool.rake_dir, -1.0, 1.0)))
    return WedgeAngle(float(beta), mu)


def wedged_segment(
    tool: RigidTool,
    slaves: np.ndarray,
    positions: np.ndarray,
    inward_hint: np.ndarray,
    advance: float,
    mu: float,
) -> tuple[WedgedSegment | None, WedgeAngle | None]:
    """The segment a removed chip leaves wedged on the rake face (None if its wedge does not lock,
    or its crack face has too few points to tell), and its wedge angle (None if not measured).
    slaves (n,): the indices of the contact points the removal put on the chip's crack face
    (above the separation); positions (n, 2): where they are at the removal; inward_hint (n, 2):
    a rough direction from each into the workpiece (to the remaining integration point it
    belongs to). The segment keeps the points whose normal faces the tool's motion."""
    if len(slaves) < 3:
        return None, None
    normal = face_normals(positions, inward_hint)
    wedge = wedge_angle(tool, positions, normal, mu)
    if wedge is None or not wedge.locks:
        return None, wedge
    # only the points that face the tool's motion are pushed: a face turned back would pull
    forward = normal[:, 0] > 0
    segment = WedgedSegment(
        np.asarray(slaves)[forward], np.asarray(positions, float)[forward], normal[forward], float(advance), wedge
    )
    return segment, wedge
