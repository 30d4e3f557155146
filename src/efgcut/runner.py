"""One cutting run from settings to its folder, with a progress bar and a log.

Above `efgcut.io` (which writes the files) and `efgcut.cutting` (which builds and simulates), below
the studies, the API and the CLI: `efgcut run` and a sweep's workers run a case with `run_case`,
`efgcut.simulate` solves one with `simulate_case`.

A run folder holds only complete results: the model is built before the folder is touched (a
set-up error leaves nothing), a rerun into the folder of an unfinished run first removes that
run's files (snapshots, temporaries of a killed write), and an interrupted run removes what it
wrote. summary.json, written last, marks a finished run.
"""

from __future__ import annotations

import os
import shutil
import time
from datetime import datetime
from pathlib import Path

from .cutting.config import CuttingCase
from .cutting.model import build_model
from .cutting.simulation import SimulationResult, simulate
from .errors import FolderError, SolverError
from .io.atomic import is_temporary, remove_stale_temporaries
from .io.results import log_footer, log_header, write_run

#: Everything a run writes into its folder (vtk/ holds the ParaView snapshots).
RUN_FILES = (
    "summary.json",
    "history.csv",
    "results.pvd",
    "forces.png",
    "damage.png",
    "run.log",
    "error.json",
    "vtk",
)


def default_run_folder(case: CuttingCase, root: Path = Path("runs")) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = root / f"{stamp}-rake{case.rake_deg:g}-theta{case.fibre_angle_deg:g}-depth{case.depth_mm:g}"
    folder, k = base, 1
    while folder.exists():
        k += 1
        folder = Path(f"{base}-{k}")
    return folder


#: The file that marks a sweep's folder (`efgcut.studies.sweep`): its case folders are the sweep's to
#: manage, so a run of its own is not written among them.
SWEEP_FILE = "sweep.json"


def sweep_folder_above(folder: Path) -> Path | None:
    """The sweep folder that holds folder (itself or a parent), or None."""
    for parent in (folder, *Path(folder).resolve().parents):
        if (parent / SWEEP_FILE).is_file():
            return parent
    return None


def check_run_folder(folder: Path, option: str = "--out") -> None:
    """Refuse a folder that a run cannot use, before any work: a file, a finished run, a folder
    of other files, or one that cannot be created or written."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise FolderError(f"{option} {folder}: is a file, not a folder. Fix: name a new folder")
    if (folder / "summary.json").exists():
        raise FolderError(f"{option} {folder}: holds a finished run already. Fix: choose another folder or remove it")
    if folder.is_dir():
        other = sorted(p.name for p in folder.iterdir() if p.name not in RUN_FILES and not is_temporary(p))
        if other:
            shown = ", ".join(other[:5]) + (" ..." if len(other) > 5 else "")
            raise FolderError(
                f"{option} {folder}: holds files that are not a run's ({shown}). Fix: name a new or empty folder"
            )
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise FolderError(
            f"{option} {folder}: {existing} is a file, so the folder cannot be created. Fix: name another folder"
        )
    if not os.access(existing, os.W_OK | os.X_OK):
        raise FolderError(f"{option} {folder}: {existing} is not writable. Fix: name a folder you can write to")


def clear_run_folder(folder: Path) -> None:
    """Remove the files of an unfinished run (a killed one, or a failed one being retried)."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    remove_stale_temporaries(folder)
    for name in RUN_FILES:
        path = folder / name
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


def run_case(
    case: CuttingCase, folder: Path, show_progress: bool = True, vtk: bool = True, figures: bool = True
) -> tuple[SimulationResult, dict]:
    """Build, simulate and write one case into folder (created; summary.json written last)."""
    t0 = time.perf_counter()
    folder = Path(folder)
    check_run_folder(folder)
    model = build_model(case)
    created = not folder.exists()
    try:
        clear_run_folder(folder)
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise FolderError(
            f"--out {folder}: cannot be created or written ({err.strerror}). Fix: name a folder you can write to"
        ) from None
    try:
        with open(folder / "run.log", "w", encoding="utf-8") as log:

            def emit(line: str) -> None:
                log.write(line + "\n")
                log.flush()

            for line in log_header(model):
                emit(line)
            try:
                result = _simulate(model, emit, show_progress)
            except SolverError as err:
                emit(f"# failed: {err}")
                raise _with_settings(err, case) from None
            except Exception as err:
                emit(f"# failed: {err}")
                raise
            for line in log_footer(result):
                emit(line)
        data = write_run(result, folder, time.perf_counter() - t0, vtk=vtk, figures=figures)
    except BaseException as err:
        if isinstance(err, Exception):
            raise  # a failed simulation keeps its run.log, which says why
        # an interrupted run (Ctrl-C, a signal) is no result: leave nothing of it
        if created:
            shutil.rmtree(folder, ignore_errors=True)
        else:
            clear_run_folder(folder)
        raise
    return result, data


def simulate_case(model, progress=None, log=None) -> SimulationResult:
    """simulate(model), with a failed factorisation naming the settings that likely caused it."""
    try:
        return simulate(model, progress=progress, log=log)
    except SolverError as err:
        raise _with_settings(err, model.case) from None


def _simulate(model, emit, show_progress: bool) -> SimulationResult:
    case = model.case
    if not show_progress:
        return simulate(model, log=emit)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    columns = [
        TextColumn("[bold]cutting"),
        BarColumn(),
        TextColumn("{task.completed:.4f}/{task.total:.3f} mm"),
        TextColumn("Fc {task.fields[fc]:6.2f} Ft {task.fields[ft]:6.2f} N/mm"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    ]
    # the bar runs to the advance at which the cut stops at the latest
    total = case.cut_limit_mm if case.multi_chip else case.max_advance_mm
    with Progress(*columns, transient=False) as bar:
        task = bar.add_task("cut", total=total, fc=0.0, ft=0.0)
        result = simulate(
            model,
            progress=lambda s, row: bar.update(task, completed=s.advance, fc=s.forces[0], ft=s.forces[1]),
            log=emit,
        )
        if case.multi_chip:
            bar.update(task, total=result.final.advance, completed=result.final.advance)
        else:
            bar.update(task, completed=total if result.chip_complete else result.final.advance)
    return result


def _with_settings(err: SolverError, case: CuttingCase) -> SolverError:
    """A failed factorisation of this model is most often a support too small for the cloud (the
    stiffness is then singular or indefinite): name d_max and the solver next to the solver's own
    message."""
    text = str(err)
    if "d_max" in text:
        return err
    return SolverError(
        f"{text.rstrip('.')}. With these settings the likely causes are setting 'd_max' (--dmax) = "
        f"{case.d_max:g}, too small for the cloud (use 1.5 to 2), or linear_solver = "
        f"'{case.linear_solver}' (try 'superlu')"
    )
