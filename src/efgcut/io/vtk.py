"""ParaView output: a .pvd collection of .vtu files per snapshot (workpiece nodes, integration
points with their damage, and the tool outline), written with meshio as point data on vertex cells."""

from __future__ import annotations

import os
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from ..assembly import strains, stresses
from ..assembly.region import vector_operator
from ..cutting.chips import active_nodes
from ..cutting.failure import closure_offsets
from ..material import LONGITUDINAL, SEPARATION, SHEAR, TRANSVERSE
from ..postprocess import FieldRecovery
from .atomic import naming, write_text_atomic


def _points3(p: np.ndarray) -> np.ndarray:
    return np.column_stack([p, np.zeros(len(p))])


#: meshio's compression of the snapshot files: zlib keeps them at about a third of their raw size
COMPRESSION = "zlib"


def _write_vtu(path: Path, mesh: meshio.Mesh) -> None:
    """meshio writes only to a path: a temporary next to the target (never in the system temp
    folder, where a killed run would leave it for good), renamed over it. A run folder's stale
    `.*.tmp` are removed when a run starts there again."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with naming(path):
            meshio.write(tmp, mesh, file_format="vtu", binary=True, compression=COMPRESSION)
            os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def mode_code(modes: np.ndarray) -> np.ndarray:
    """A single code per point for colouring: 0 intact, 1 transverse, 2 shear, 3 longitudinal, 4 separated."""
    code = np.zeros(len(modes), int)
    code[(modes & TRANSVERSE) > 0] = 1
    code[(modes & SHEAR) > 0] = 2
    code[(modes & LONGITUDINAL) > 0] = 3
    code[(modes & SEPARATION) > 0] = 4
    return code


def _vertices(points: np.ndarray, keep: np.ndarray, data: dict) -> meshio.Mesh:
    """A mesh of vertex cells at the kept points, with their share of each point-data array.
    Fields are written in single precision (7 digits, what a plot shows; half the file and of
    its compression time), codes as integers; the points' places keep double precision."""
    return meshio.Mesh(
        _points3(points[keep]),
        [("vertex", np.arange(int(keep.sum()))[:, None])],
        point_data={name: _single(values[keep]) for name, values in data.items()},
    )


def _single(values: np.ndarray) -> np.ndarray:
    return values.astype(np.float32) if np.issubdtype(values.dtype, np.floating) else values


class VtkWriter:
    """Writes snapshots of a simulation into folder/vtk and the collection folder/results.pvd."""

    def __init__(self, folder: Path, model):
        self.folder = Path(folder)
        self.model = model
        region = model.region
        self._at_nodes = FieldRecovery(region, region.nodes)
        self._ip_disp = vector_operator(region.phi)
        from scipy.spatial import cKDTree

        self._node_ip = cKDTree(region.points).query(region.nodes)[1]
        self.entries: list[tuple[float, int, str]] = []

    def write(self, index: int, state) -> None:
        """Snapshot `index` of state: its files, then the collection with it."""
        parts = self._meshes(index, state)
        for rel, mesh in parts:
            _write_vtu(self.folder / rel, mesh)
        self._add(state.advance, parts)

    def write_all(self, snapshots, workers: int = 2) -> None:
        """Every snapshot, its files compressed and written on `workers` threads (zlib releases
        the GIL, and compression is most of a snapshot's cost: 0.12 of 0.14 s for 34,000 points).
        The collection is rewritten as each snapshot's files are complete, in order, so that an
        interrupted write leaves a collection of whole snapshots; at most 2 x workers snapshots
        wait in memory."""
        if workers <= 1:
            for i, state in enumerate(snapshots):
                self.write(i, state)
            return
        pending: deque = deque()
        with ThreadPoolExecutor(max_workers=workers) as pool:
            try:
                for i, state in enumerate(snapshots):
                    parts = self._meshes(i, state)
                    files = [pool.submit(_write_vtu, self.folder / rel, mesh) for rel, mesh in parts]
                    pending.append((state.advance, parts, files))
                    while len(pending) > 2 * workers or (pending and all(f.done() for f in pending[0][2])):
                        self._finish(pending.popleft())
                while pending:
                    self._finish(pending.popleft())
            except BaseException:
                for _, _, files in pending:
                    for f in files:
                        f.cancel()
                raise

    def _finish(self, item) -> None:
        advance, parts, files = item
        for f in files:
            f.result()  # re-raises a failed write (a full disk) here
        self._add(advance, parts)

    def _add(self, advance: float, parts) -> None:
        for part, (rel, _) in enumerate(parts):
            self.entries.append((advance, part, rel))
        self.write_collection()

    def _meshes(self, index: int, state) -> list[tuple[str, meshio.Mesh]]:
        """Snapshot `index`'s files (relative paths) and meshes: workpiece nodes, integration
        points, tool outline."""
        m = self.model
        region = m.region
        modes = state.modes
        D_ip = m.failure.point_stiffness(state.damage)
        at_nodes = self._at_nodes(state.u, D_ip[self._node_ip])
        u_nodes, sig_nodes = at_nodes.displacement, at_nodes.stress
        # the continuous closure law's stress offsets (a node takes its nearest point's)
        closure = closure_offsets(state.damage)
        offsets = None if closure is None else closure.offset_stress()
        if offsets is not None:
            sig_nodes = sig_nodes + offsets[self._node_ip]
        # removed chips are gone: their integration points, and the nodes that hold nothing else
        removed = state.damage.removed
        keep_ip = np.ones(region.n_points, bool) if removed is None else ~removed
        keep_node = np.ones(region.n_nodes, bool) if removed is None else active_nodes(region, removed)
        work = _vertices(
            region.nodes,
            keep_node,
            {
                "displacement": _points3(u_nodes),
                "stress_xx": sig_nodes[:, 0],
                "stress_yy": sig_nodes[:, 1],
                "stress_xy": sig_nodes[:, 2],
                "damage_mode": mode_code(modes[self._node_ip]).astype(np.int32),
            },
        )
        sig_ip = stresses(D_ip, strains(m.region, state.u))
        if offsets is not None:
            sig_ip = sig_ip + offsets
        s_mat = m.material.to_material_axes(sig_ip)
        ips = _vertices(
            region.points,
            keep_ip,
            {
                "displacement": _points3((self._ip_disp @ state.u).reshape(-1, 2)),
                "stress_xx": sig_ip[:, 0],
                "stress_yy": sig_ip[:, 1],
                "stress_xy": sig_ip[:, 2],
                "stress_11": s_mat[:, 0],
                "stress_22": s_mat[:, 1],
                "stress_12": s_mat[:, 2],
                "damage_mode": mode_code(modes).astype(np.int32),
                "failure_flags": modes.astype(np.int32),
                **self._damage_fields(state),
            },
        )
        outline = m.tool.outline(state.advance, length=4 * m.case.depth_mm)
        tool = meshio.Mesh(
            _points3(outline),
            [("line", np.column_stack([np.arange(len(outline) - 1), np.arange(1, len(outline))]))],
        )
        parts = (("workpiece", work), ("points", ips), ("tool", tool))
        return [(f"vtk/{name}_{index:04d}.vtu", mesh) for name, mesh in parts]

    def _damage_fields(self, state) -> dict:
        """The failure model's damage variables (0..1) per mode at every integration point (the
        progressive model's; nothing for the models with instant degradation)."""
        fields = self.model.failure.damage_fields(state.damage)
        return {"damage_" + label.replace(" ", "_").replace("-", "_"): f for label, f in fields.items()}

    def write_collection(self) -> None:
        lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1">', "  <Collection>"]
        for t, part, rel in self.entries:
            lines.append(f'    <DataSet timestep="{t:.9g}" part="{part}" file={quoteattr(rel)}/>')
        lines += ["  </Collection>", "</VTKFile>", ""]
        with naming(self.folder / "results.pvd"):
            write_text_atomic(self.folder / "results.pvd", "\n".join(lines))
