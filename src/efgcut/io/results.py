"""The files of one run: summary.json, history.csv, results.pvd (+ vtk/), forces.png, damage.png, run.log.

summary.json is written last and atomically: its presence means the run finished and every other
file is complete.
"""

from __future__ import annotations

import time
from pathlib import Path

from .._version import __version__
from ..cutting.failure import subsurface_damage
from .atomic import write_csv_atomic, write_json_atomic
from .plots import damage_figure, forces_figure
from .vtk import VtkWriter

#: Mean and RMS forces after the first chip in summary.json (N/mm).
STEADY_KEYS = ("mean_cutting_force", "mean_thrust_force", "rms_cutting_force", "rms_thrust_force")


def summary(result, wall_time_s: float) -> dict:
    m = result.model
    c = result.counters
    steady = result.steady or {}
    return {
        "efgcut_version": __version__,
        "inputs": m.case.model_dump(mode="json"),
        "cutting_force": result.cutting_force,
        "thrust_force": result.thrust_force,
        "peak_cutting_force": result.peak_cutting_force,
        "peak_thrust_force": result.peak_thrust_force,
        "force_units": "N/mm (per unit cutting width); Fc along +x, Ft along -y, on the workpiece",
        "tool_advance_at_chip": result.advance_at_chip,
        "chip_complete": result.chip_complete,
        # consecutive chips: each chip, and the forces averaged over the advance after the first
        # (None for a single chip); why the cut ended
        "n_chips": len(result.chips),
        "chips": [chip.as_dict() for chip in result.chips],
        **{key: steady.get(key) for key in STEADY_KEYS},
        "steady_advance_mm": [steady["from_mm"], steady["to_mm"]] if result.steady else None,
        "stop_reason": result.stop_reason,
        "stop_message": result.stop_message,
        # below the cutting plane, from the final state (per mode; depths in mm)
        "subsurface_damage_depth_mm": subsurface_damage(
            m.region.points, result.final.modes, m.workpiece.y_cut, m.case.plane_spacing
        ),
        "n_nodes": m.region.n_nodes,
        "n_integration_points": m.region.n_points,
        "finest_cell_mm": m.workpiece.h_fine,
        "n_increments": c.increments,
        "n_newton_iterations": c.newton_iterations,
        "n_cutbacks": c.cutbacks,
        "n_factorizations": c.factorizations,
        "n_back_substitutions": c.back_substitutions,
        "n_failure_loops": c.failure_loops,
        "n_damage_updates": c.damage_updates,
        "phase_times_s": {**{f"setup_{k}": v for k, v in m.timings.items()}, **c.times},
        "wall_time_s": wall_time_s,
    }


def write_run(result, folder: Path, wall_time_s: float, vtk: bool = True, figures: bool = True) -> dict:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    write_csv_atomic(folder / "history.csv", result.history)
    if vtk:
        writer = VtkWriter(folder, result.model)
        for i, snap in enumerate(result.snapshots):
            writer.write(i, snap)
    if figures:
        forces_figure(result, folder / "forces.png")
        damage_figure(result, folder / "damage.png")
    output_s = time.perf_counter() - t
    data = summary(result, wall_time_s + output_s)
    data["phase_times_s"]["output"] = output_s
    write_json_atomic(folder / "summary.json", data)
    return data
