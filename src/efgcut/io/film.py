"""A film of the cut: the failure modes of the workpiece near the tool, the tool outline and each
chip's removal, one frame per converged increment, as an animated GIF (and an MP4 where ffmpeg
is installed).

A run records what the film needs while it cuts (`FrameRecorder`, fed by the stepper's progress
callback): the integration points of a window around the tool's path once, and per converged
state the tool advance, the forces, the chips cut, the points' displacements (float32), failure
modes (one code per point) and which points a removed chip took. `frames.npz` holds that record,
written atomically, so that `efgcut animate RUN_DIR` draws the film again (at another frame rate)
without the model. `write_film` draws it: one figure whose artists are updated frame by frame,
which keeps a film of a few dozen frames to a few seconds.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402

from ..assembly.region import vector_operator  # noqa: E402
from ..errors import EfgcutError  # noqa: E402
from .atomic import write_bytes_atomic  # noqa: E402
from .plots import MODE_COLOURS, MODE_LABELS  # noqa: E402
from .vtk import mode_code  # noqa: E402

FRAMES_FILE = "frames.npz"
GIF_FILE = "film.gif"
MP4_FILE = "film.mp4"
#: Frames a run keeps at most: past it every other frame is dropped (and from then on every
#: other state recorded), so that a long multi-chip cut keeps a bounded record.
MAX_FRAMES = 400
#: The window of the film around the tool tip's path, in depths of cut: behind, ahead, below.
WINDOW_DEPTHS = (3.0, 4.0, 2.0)


class FrameRecorder:
    """The film's record of one run, fed with each converged state (`add`), saved as frames.npz."""

    def __init__(self, model, max_frames: int = MAX_FRAMES):
        case, wp, region = model.case, model.workpiece, model.region
        a = case.depth_mm
        behind, ahead, below = WINDOW_DEPTHS
        reach = case.cut_limit_mm if case.multi_chip else case.max_advance_mm
        p = region.points
        sel = (p[:, 0] > wp.x_tip - behind * a) & (p[:, 0] < wp.x_tip + reach + ahead * a)
        sel &= p[:, 1] > wp.y_cut - below * a
        self.index = np.flatnonzero(sel)
        self._interpolate = vector_operator(region.phi[self.index])
        self.meta = {
            "points": p[self.index].astype(np.float32),
            "tool_outline": model.tool.outline(0.0, length=2.5 * a).astype(np.float32),
            "tip": np.array([wp.x_tip, wp.y_cut]),
            "depth_mm": np.array(a),
            "height_mm": np.array(case.height_mm),
            "title": np.array(
                f"{case.material}, rake {case.rake_deg:g}°, fibres {case.fibre_angle_deg:g}°, depth {a:g} mm"
            ),
        }
        self.max_frames, self.stride, self._seen = max_frames, 1, 0
        self.frames: list[dict] = []
        self._add(0.0, (0.0, 0.0), 0, np.zeros(region.n_dof), np.zeros(region.n_points, int), None)

    def add(self, state, row: dict) -> None:
        """Record a converged state (the stepper's progress callback: state and its history row)."""
        self._seen += 1
        if self._seen % self.stride:
            return
        self._add(state.advance, state.forces, int(row.get("chips", 0)), state.u, state.modes, state.damage.removed)
        if len(self.frames) > self.max_frames:
            self.frames = self.frames[::2]
            self.stride *= 2

    def _add(self, advance, forces, chips, u, modes, removed) -> None:
        gone = np.zeros(len(self.index), bool) if removed is None else np.asarray(removed)[self.index]
        self.frames.append(
            {
                "advance": float(advance),
                "forces": (float(forces[0]), float(forces[1])),
                "chips": chips,
                "u": (self._interpolate @ u).reshape(-1, 2).astype(np.float32),
                "code": mode_code(np.asarray(modes)[self.index]).astype(np.uint8),
                "removed": gone,
            }
        )

    def finish(self, state, chips: int) -> None:
        """Make sure the last state is the last frame (a thinned record may have skipped it)."""
        if self.frames[-1]["advance"] != state.advance or self.frames[-1]["chips"] != chips:
            self._add(state.advance, state.forces, chips, state.u, state.modes, state.damage.removed)

    def save(self, path: Path) -> None:
        f = self.frames
        buf = io.BytesIO()
        np.savez_compressed(
            buf,
            **self.meta,
            advance=np.array([x["advance"] for x in f]),
            forces=np.array([x["forces"] for x in f]),
            chips=np.array([x["chips"] for x in f]),
            u=np.stack([x["u"] for x in f]),
            code=np.stack([x["code"] for x in f]),
            removed=np.packbits(np.stack([x["removed"] for x in f]), axis=1),
        )
        write_bytes_atomic(path, buf.getvalue())


@dataclass(frozen=True)
class Frames:
    """frames.npz read back: per frame (n_frames, ...) arrays; points (n, 2) of the window."""

    points: np.ndarray
    tool_outline: np.ndarray
    tip: np.ndarray
    depth_mm: float
    height_mm: float
    title: str
    advance: np.ndarray
    forces: np.ndarray
    chips: np.ndarray
    u: np.ndarray
    code: np.ndarray
    removed: np.ndarray

    @classmethod
    def load(cls, path: Path) -> Frames:
        try:
            with np.load(path) as data:
                n = len(data["points"])
                values = {k: data[k] for k in data.files}
        except (OSError, ValueError, KeyError) as err:
            raise EfgcutError(
                f"{path}: is not a readable frame record ({err}). Fix: run the case again with `efgcut run --animate`"
            ) from None
        values["removed"] = np.unpackbits(values["removed"], axis=1, count=n).astype(bool)
        values["depth_mm"], values["height_mm"] = float(values["depth_mm"]), float(values["height_mm"])
        values["title"] = str(values["title"])
        return cls(**values)

    def pick(self, every_um: float | None) -> np.ndarray:
        """The frames to draw: all of them, or with every_um the last frame at or before each
        multiple of that advance (and the first and last frames, and every frame a chip left)."""
        n = len(self.advance)
        if not every_um:
            return np.arange(n)
        marks = np.floor(self.advance * 1000.0 / every_um + 1e-9)
        keep = np.r_[marks[1:] != marks[:-1], True] | np.r_[True, self.chips[1:] != self.chips[:-1]]
        keep[0] = True
        return np.flatnonzero(keep)


def writers() -> list[str]:
    """The film files that can be written here: the GIF always, the MP4 where ffmpeg is installed."""
    return [GIF_FILE] + ([MP4_FILE] if animation.writers.is_available("ffmpeg") else [])


def write_film(frames: Frames, paths: dict[str, Path], fps: float = 8.0, every_um: float | None = None) -> int:
    """Draw the film into paths ({GIF_FILE: path, MP4_FILE: path}, those of `writers()`); returns
    the number of frames."""
    chosen = frames.pick(every_um)
    film = _Film(frames)
    try:
        for name, path in paths.items():
            path = Path(path)
            # the temporary of a killed write is one a run folder knows as such (`.NAME.*.tmp`)
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            if name == GIF_FILE:
                writer = _AtomicGif(fps=fps)
            else:
                writer = animation.FFMpegWriter(fps=fps, extra_args=["-f", "mp4"])
            try:
                with writer.saving(film.fig, str(tmp if name != GIF_FILE else path), dpi=100):
                    for i in chosen:
                        film.draw(i)
                        writer.grab_frame()
                if name != GIF_FILE:
                    os.replace(tmp, path)
            finally:
                tmp.unlink(missing_ok=True)
    finally:
        plt.close(film.fig)
    return len(chosen)


class _AtomicGif(animation.PillowWriter):
    """matplotlib's GIF writer, its file written atomically (`write_bytes_atomic`)."""

    def finish(self):
        buf = io.BytesIO()
        self._frames[0].save(
            buf, format="GIF", save_all=True, append_images=self._frames[1:], duration=int(1000 / self.fps), loop=0
        )
        write_bytes_atomic(Path(self.outfile), buf.getvalue())


class _Film:
    """The figure of the film: the window's points coloured by failure mode, the tool, the force
    against advance with a marker at the frame's advance; `draw(i)` moves them to frame i."""

    def __init__(self, f: Frames):
        self.f = f
        a, (x_tip, y_cut) = f.depth_mm, f.tip
        behind, ahead, below = WINDOW_DEPTHS
        self.box = (x_tip - behind * a, x_tip + f.advance.max() + ahead * a, y_cut - below * a, f.height_mm + a)
        p = f.points
        self.inside = (p[:, 0] > self.box[0]) & (p[:, 0] < self.box[1]) & (p[:, 1] > self.box[2])
        self.colours = np.array([matplotlib.colors.to_rgba(c) for c in MODE_COLOURS])
        self.fig, (self.ax, self.force_ax) = plt.subplots(2, 1, figsize=(7.0, 6.0), height_ratios=(3, 1.2))
        self._force_axes()
        self._workpiece_axes()

    def _workpiece_axes(self) -> None:
        ax, box = self.ax, self.box
        ax.set_title("\n", fontsize=9)  # two lines, so that the layout leaves room for the frames' titles
        ax.set_xlim(box[0], box[1])
        ax.set_ylim(box[2], box[3])
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        self.fig.tight_layout()
        # markers that tile the workpiece: the axes' area in points^2 over the points it shows
        w, h = ax.get_window_extent().size * 72.0 / self.fig.dpi
        solid = (min(self.f.height_mm, box[3]) - box[2]) / (box[3] - box[2])
        size = float(np.clip(0.8 * w * h * solid / max(1, int(self.inside.sum())), 0.3, 30.0))
        self.points = ax.scatter(self.f.points[self.inside, 0], self.f.points[self.inside, 1], s=size, linewidths=0)
        self.tool = plt.Polygon(self.f.tool_outline, closed=True, fc="#7f7f7f", ec="k", alpha=0.6, lw=1.2)
        ax.add_patch(self.tool)
        for label, colour in zip(MODE_LABELS, MODE_COLOURS):
            ax.scatter([], [], s=12, c=colour, label=label)
        ax.legend(loc="lower right", fontsize=6, markerscale=1.5)

    def _force_axes(self) -> None:
        f, ax = self.f, self.force_ax
        um = f.advance * 1000.0
        ax.plot(um, f.forces[:, 0], "-", color="C0", lw=1, label="$F_c$")
        ax.plot(um, f.forces[:, 1], "-", color="C1", lw=1, label="$F_t$")
        for k in np.flatnonzero(np.diff(f.chips) > 0) + 1:
            ax.axvline(um[k], color="0.5", ls="--", lw=0.8)
        (self.marker,) = ax.plot([], [], "o", color="C0", ms=4)
        ax.set_xlabel("tool advance (µm)")
        ax.set_ylabel("N/mm")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")

    def draw(self, i: int) -> None:
        f = self.f
        keep = ~f.removed[i][self.inside]
        self.points.set_offsets((f.points + f.u[i])[self.inside][keep])
        self.points.set_facecolors(self.colours[f.code[i][self.inside][keep]])
        self.tool.set_xy(f.tool_outline + [f.advance[i], 0.0])
        self.marker.set_data([f.advance[i] * 1000.0], [f.forces[i, 0]])
        chips = int(f.chips[i])
        self.ax.set_title(
            f"{f.title}\nadvance {f.advance[i] * 1000:.1f} µm, Fc {f.forces[i, 0]:.1f} N/mm"
            + (f", {chips} chip{'s' if chips > 1 else ''}" if chips else ""),
            fontsize=9,
        )
