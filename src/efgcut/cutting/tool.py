"""The rigid tool: a wedge from rake and clearance angles with an optional edge radius.

From the tip the rake face runs in direction (-sin gamma, cos gamma) and the clearance face in
(-cos alpha, sin alpha) (docs/model.md, sec. 1). The tool is the wedge between them; with an edge radius rho
it is the wedge shrunk by rho and then grown by rho (a Minkowski sum with a disc), which rounds
the tip with an arc tangent to both faces and leaves the faces where they were. Its signed
distance is exact: negative inside the tool.

A query also says which part of the tool each point is nearest (`ToolPart`: the rake face, the
rounded edge, the clearance face; a detached chip wedged on the rake face, which moves with the
tool, is the fourth, `efgcut.cutting.segment`), so that a contact force can be booked to the part
that carries it; the contact law itself knows nothing of parts.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace

import numpy as np


class ToolPart(enum.IntEnum):
    """The part of the tool a point's gap and normal refer to (`ToolQuery.part`)."""

    RAKE = 0  # the rake face
    EDGE = 1  # the rounded cutting edge (none on a sharp tool)
    FLANK = 2  # the clearance (flank) face
    SEGMENT = 3  # a detached chip wedged on the rake face (`efgcut.cutting.segment`), moving with the tool

    @property
    def label(self) -> str:
        """Its name in the outputs' column and key names."""
        return self.name.lower()


#: The parts in the order of ToolPart's values (the rows of a per-part array).
TOOL_PARTS = tuple(p.label for p in ToolPart)


@dataclass(frozen=True)
class ToolQuery:
    """Signed distance (mm, < 0 inside), outward unit normal (n, 2), the normal's derivative
    d n / d x (n, 2, 2), non-zero on the rounded edge only, and the part of the tool (n,) (a
    `ToolPart` value) the distance and normal belong to."""

    gap: np.ndarray
    normal: np.ndarray
    dnormal: np.ndarray
    part: np.ndarray

    @property
    def on_edge(self) -> np.ndarray:
        """(n,) bool: on the rounded edge (never for a sharp tool)."""
        return self.part == ToolPart.EDGE


@dataclass(frozen=True)
class RigidTool:
    rake_deg: float
    clearance_deg: float
    edge_radius: float
    tip: tuple[float, float]
    #: the edge radius (mm) the machined surface below the cutting plane sees (query's `below`):
    #: at least the resolution of the cloud, so that a sharp edge does not catch it
    passing_radius: float = 0.0

    @property
    def rake_dir(self) -> np.ndarray:
        g = np.deg2rad(self.rake_deg)
        return np.array([-np.sin(g), np.cos(g)])

    @property
    def clearance_dir(self) -> np.ndarray:
        a = np.deg2rad(self.clearance_deg)
        return np.array([-np.cos(a), np.sin(a)])

    @property
    def rake_normal(self) -> np.ndarray:
        g = np.deg2rad(self.rake_deg)
        return np.array([np.cos(g), np.sin(g)])

    @property
    def clearance_normal(self) -> np.ndarray:
        a = np.deg2rad(self.clearance_deg)
        return np.array([-np.sin(a), -np.cos(a)])

    @classmethod
    def on_plane(
        cls, rake_deg: float, clearance_deg: float, edge_radius: float, corner: tuple[float, float], **kw
    ) -> RigidTool:
        """The tool whose lowest point lies at the height of `corner` (x0, y_c), its rake face on the
        line through the corner: a sharp tool's tip is the corner; a rounded edge's arc bottoms out
        on the cutting plane, so that the depth of cut is measured to the surface the edge leaves
        (the uncut chip thickness of orthogonal cutting) and the tool is the sharp one moved along
        its rake face by `lift`."""
        sharp = cls(rake_deg, clearance_deg, edge_radius, corner, **kw)
        lift = sharp.lift
        g = np.deg2rad(rake_deg)
        return replace(sharp, tip=(corner[0] + lift * np.tan(g), corner[1] - lift))

    @property
    def lift(self) -> float:
        """How far (mm) the lowest point of the rounded edge lies above the tip of the sharp wedge
        its faces make (0 for a sharp tool): with a positive clearance the arc's bottom, the
        apex's height less the radius."""
        if self.edge_radius <= 0:
            return 0.0
        return float(self.apex(0.0)[1] - self.tip[1] - self.edge_radius)

    def apex(self, advance: float) -> np.ndarray:
        """Apex of the inner (shrunk) wedge at a tool advance (mm)."""
        tip = np.array(self.tip) + [advance, 0.0]
        if self.edge_radius <= 0:
            return tip
        bis = self.rake_dir + self.clearance_dir
        bis /= np.linalg.norm(bis)
        half = 0.5 * np.arccos(np.clip(self.rake_dir @ self.clearance_dir, -1, 1))
        return tip + bis * self.edge_radius / np.sin(half)

    def query(self, points: np.ndarray, advance: float, below: np.ndarray | None = None) -> ToolQuery:
        """Signed distance to the tool and its gradient at (n, 2) points, tool advanced by `advance`.
        below: (n,) points of the material under the cutting plane (the surfaces a removed chip
        leaves on the machined surface), which see the edge rounded to passing_radius.

        The part: inside the (shrunk) wedge the face whose normal is used (the nearer face line),
        outside it the face whose flat part is nearest, or the edge where the nearest point is on
        the arc. A sharp tool has no edge: a below point on the passing arc belongs to the face
        whose normal is nearer the arc's normal there."""
        q = np.asarray(points, float) - self.apex(advance)
        normals = np.stack([self.rake_normal, self.clearance_normal])  # (2 faces, 2)
        dirs = np.stack([self.rake_dir, self.clearance_dir])
        d_face = q @ normals.T  # (n, 2) signed distances to the two face lines
        along = q @ dirs.T
        inside = np.all(d_face <= 0, axis=1)
        r_apex = np.linalg.norm(q, axis=1)
        # Outside: distance to the nearer ray; a ray's nearest point is the apex when `along` <= 0.
        dist_ray = np.where(along > 0, np.abs(d_face), r_apex[:, None])
        nearest = np.argmin(dist_ray, axis=1)
        rows = np.arange(len(q))
        out_dist = dist_ray[rows, nearest]
        at_apex = along[rows, nearest] <= 0
        face_in = np.argmax(d_face, axis=1)
        gap = np.where(inside, d_face[rows, face_in], out_dist)
        face = np.where(inside, face_in, nearest)
        normal = normals[face].copy()
        curved = ~inside & at_apex & (r_apex > 0)
        normal[curved] = q[curved] / r_apex[curved, None]
        dnormal = np.zeros((len(q), 2, 2))
        if np.any(curved):
            nc = normal[curved]
            dnormal[curved] = (np.eye(2)[None] - nc[:, :, None] * nc[:, None, :]) / r_apex[curved, None, None]
        gap = gap - self.edge_radius
        part = np.where(face == 0, ToolPart.RAKE, ToolPart.FLANK)
        part[curved & (self.edge_radius > 0)] = ToolPart.EDGE
        if below is not None and np.any(below) and self.passing_radius > self.edge_radius:
            # Material below the cutting plane passes under the cutting edge. A sharp edge would
            # catch a surface point at its own height on the rake face and push it along, or,
            # without the rake face, snap it from the edge to the clearance face; the edge rounded
            # to passing_radius (the faces stay where they are) turns it under smoothly.
            edge = replace(self, edge_radius=self.passing_radius, passing_radius=0.0).query(points[below], advance)
            gap[below], normal[below], dnormal[below] = edge.gap, edge.normal, edge.dnormal
            part[below] = self._passing_part(edge)
        return ToolQuery(gap=gap, normal=normal, dnormal=dnormal, part=part)

    def _passing_part(self, edge: ToolQuery) -> np.ndarray:
        """The parts of a query on the edge rounded to passing_radius, for this tool: its arc is
        this tool's edge if it has one, else split between the faces where its normal bisects
        theirs."""
        if self.edge_radius > 0:
            return edge.part
        nearer_rake = edge.normal @ self.rake_normal >= edge.normal @ self.clearance_normal
        return np.where(edge.on_edge, np.where(nearer_rake, ToolPart.RAKE, ToolPart.FLANK), edge.part)

    def outline(self, advance: float, length: float = 1.0, n_arc: int = 24) -> np.ndarray:
        """Tool outline (m, 2), from the end of the rake face round the tip to the clearance face."""
        tip = np.array(self.tip) + [advance, 0.0]
        if self.edge_radius <= 0:
            return np.array([tip + length * self.rake_dir, tip, tip + length * self.clearance_dir])
        c = self.apex(advance)
        # the arc runs clockwise, outside the tool, from the rake face's normal to the clearance face's
        # (through the bisector of the two normals, the shorter way round)
        a0 = np.arctan2(*self.rake_normal[::-1])
        a1 = np.arctan2(*self.clearance_normal[::-1])
        if a1 > a0:
            a1 -= 2 * np.pi
        angles = np.linspace(a0, a1, n_arc)
        arc = c + self.edge_radius * np.column_stack([np.cos(angles), np.sin(angles)])
        return np.vstack([arc[0] + length * self.rake_dir, arc, arc[-1] + length * self.clearance_dir])
