"""The files of one run: summary.json, history.csv, results.pvd (+ vtk/), forces.png, damage.png,
and with a film frames.npz, film.gif (and film.mp4).

summary.json is written last and atomically: its presence means the run finished and every other
file is complete. What it holds is the schema of `efgcut.cutting.results`. run.log is written by
whoever runs the case (`efgcut.runner.run_case`, or `CuttingResult.save` from its kept lines).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from ..cutting.results import summary
from .atomic import naming, write_csv_atomic, write_json_atomic
from .plots import damage_figure, forces_figure
from .vtk import VtkWriter


def write_frames_and_film(frames, result, path) -> None:
    """frames.npz and the film drawn from it (`efgcut.io.film`), each name recorded first."""
    from .film import FRAMES_FILE, Frames, write_film, writers

    frames.finish(result.final, len(result.chips) or int(result.chip_complete))
    frames.save(path(FRAMES_FILE))
    write_film(Frames.load(path(FRAMES_FILE)), {name: path(name) for name in writers()})


def log_header(model) -> list[str]:
    """The first lines of run.log: the settings and the model's size."""
    return [
        f"# efgcut run, settings: {model.case.model_dump_json()}",
        f"# {model.region.n_nodes} nodes, {model.region.n_points} integration points, "
        f"finest cell {model.workpiece.h_fine:.4g} mm, {model.n_slaves} contact points",
    ]


def log_footer(result) -> list[str]:
    """The last lines of run.log: the first chip, and for consecutive chips how the cut ended."""
    lines = [
        f"# chip complete: {result.chip_complete} at advance {result.advance_at_chip}; "
        f"Fc {result.cutting_force:.4g} N/mm, Ft {result.thrust_force:.4g} N/mm"
    ]
    if result.model.case.multi_chip:
        reason = getattr(result.stop_reason, "value", result.stop_reason)
        lines.append(f"# {len(result.chips)} chip(s), stopped by {reason}; after the first: {result.steady}")
    return lines


def write_run(
    result, folder: Path, wall_time_s: float, vtk: bool = True, figures: bool = True, record=None, frames=None
) -> dict:
    """Write a run's result files into folder (which exists), summary.json last. record(name),
    if given, is told each file or folder's name before it is created and returns its path (the
    folder's owner keeps the list: `efgcut.io.folder.OwnedFolder.record`). frames: the run's
    `FrameRecorder`, whose record (frames.npz) and film (film.gif, film.mp4) are written too."""
    folder = Path(folder)
    path = record or (lambda name: folder / name)
    t = time.perf_counter()
    # an OSError (a full disk) names the file it could not write (`naming`)
    with naming(path("history.csv")):
        write_csv_atomic(folder / "history.csv", result.history)
    if vtk:
        path("vtk"), path("results.pvd")
        VtkWriter(folder, result.model).write_all(result.snapshots, workers=min(2, os.cpu_count() or 1))
    if figures:
        with naming(path("forces.png")):
            forces_figure(result, folder / "forces.png")
        with naming(path("damage.png")):
            damage_figure(result, folder / "damage.png")
    if frames is not None:
        write_frames_and_film(frames, result, path)
    output_s = time.perf_counter() - t
    data = summary(result, wall_time_s + output_s)
    data["phase_times_s"]["output"] = output_s
    with naming(path("summary.json")):
        write_json_atomic(folder / "summary.json", data)
    return data
