"""One cutting run from settings to result files, with a progress bar and a log."""

from __future__ import annotations

import time
from datetime import datetime
from pathlib import Path

from .config import CuttingCase
from .model import build_model
from .simulation import SimulationResult, simulate


def default_run_folder(case: CuttingCase, root: Path = Path("runs")) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = root / f"{stamp}-rake{case.rake_deg:g}-theta{case.fibre_angle_deg:g}-depth{case.depth_mm:g}"
    folder, k = base, 1
    while folder.exists():
        k += 1
        folder = Path(f"{base}-{k}")
    return folder


def run_case(case: CuttingCase, folder: Path, show_progress: bool = True, vtk: bool = True,
             figures: bool = True) -> tuple[SimulationResult, dict]:
    """Build, simulate and write one case into folder (created; summary.json written last)."""
    from ..io.results import write_run

    t0 = time.perf_counter()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    log_path = folder / "run.log"
    with open(log_path, "w") as log:
        log.write(f"# efgcut run, settings: {case.model_dump_json()}\n")
        model = build_model(case)
        log.write(f"# {model.region.n_nodes} nodes, {model.region.n_points} integration points, "
                  f"finest cell {model.workpiece.h_fine:.4g} mm, {model.n_slaves} contact points\n")

        def emit(line: str) -> None:
            log.write(line + "\n")
            log.flush()

        if show_progress:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            columns = [TextColumn("[bold]cutting"), BarColumn(), TextColumn("{task.completed:.4f}/{task.total:.3f} mm"),
                       TextColumn("Fc {task.fields[fc]:6.2f} Ft {task.fields[ft]:6.2f} N/mm"),
                       TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
            with Progress(*columns, transient=False) as bar:
                task = bar.add_task("cut", total=case.max_advance_mm, fc=0.0, ft=0.0)
                result = simulate(model, progress=lambda s, row: bar.update(task, completed=s.advance, fc=s.forces[0], ft=s.forces[1]),
                                  log=emit)
                bar.update(task, completed=case.max_advance_mm if result.chip_complete else result.final.advance)
        else:
            result = simulate(model, log=emit)
        emit(f"# chip complete: {result.chip_complete} at advance {result.advance_at_chip}; "
             f"Fc {result.cutting_force:.4g} N/mm, Ft {result.thrust_force:.4g} N/mm")
    data = write_run(result, folder, time.perf_counter() - t0, vtk=vtk, figures=figures)
    return result, data
