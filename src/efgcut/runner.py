"""One cutting run from settings to its folder, with a progress bar and a log.

Above `efgcut.io` (which writes the files) and `efgcut.cutting` (which builds and simulates), below
the studies, the API and the CLI: `efgcut run` and a sweep's workers run a case with `run_case`,
`efgcut.simulate` solves one with `simulate_case`.

A run owns its folder while it writes (`efgcut.io.folder`): it holds the folder's lock, so a
second run into the same folder is refused naming the first, and it records every file it
creates, so that efgcut only ever deletes what it wrote itself. The model is built before the
folder is touched (a set-up error leaves nothing); a rerun into the folder of an unfinished run
first removes what that run recorded; an interrupted run removes what it wrote; a folder that
holds anything else is refused. summary.json, written last, marks a finished run.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from datetime import datetime
from pathlib import Path
from typing import NamedTuple

from .cutting.config import IDENTITY_EXCLUDED, CuttingCase
from .cutting.model import build_model
from .cutting.simulation import SimulationResult, simulate
from .errors import FolderError, OutputError, SolverError
from .io.atomic import naming
from .io.folder import RECORD_FILE, OwnedFolder, check_folder_path, exclusive_lock, foreign_names, record_problem
from .io.results import log_footer, log_header, write_run


def default_run_folder(case: CuttingCase, root: Path = Path("runs")) -> Path:
    """A new run's folder name: the time, the settings a reader looks for first, and a short hash
    of every setting, so that runs started in the same second with other settings never share a
    name. The folder is created by `run_case(..., unique=True)`, which adds -2, -3, ... if a run
    of the same settings took the name in the same second."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    digest = hashlib.sha1(case.model_dump_json(exclude=set(IDENTITY_EXCLUDED)).encode()).hexdigest()[:6]
    return root / f"{stamp}-rake{case.rake_deg:g}-theta{case.fibre_angle_deg:g}-depth{case.depth_mm:g}-{digest}"


#: The file that marks a sweep's folder (`efgcut.studies.sweep`): its case folders are the sweep's to
#: manage, so a run of its own is not written among them.
SWEEP_FILE = "sweep.json"


def sweep_folder_above(folder: Path) -> Path | None:
    """The sweep folder that holds folder (itself or a parent), or None."""
    # realpath, not Path.resolve: a link that loops is named by check_folder_path, not a RuntimeError
    for parent in (folder, *Path(os.path.realpath(folder)).parents):
        if (parent / SWEEP_FILE).is_file():
            return parent
    return None


def check_own_run_folder(folder: Path, option: str = "--out") -> None:
    """check_run_folder for a run of its own (`efgcut run`, `CuttingResult.save`), which may not
    write among a sweep's case folders either."""
    check_folder_path(Path(folder), option)
    root = sweep_folder_above(Path(folder))
    if root is not None:
        raise FolderError(
            f"{option} {folder}: is inside the sweep folder {root}, whose case folders the sweep "
            "manages. Fix: name a folder outside it"
        )
    check_run_folder(folder, option)


def check_run_folder(folder: Path, option: str = "--out") -> None:
    """Refuse a folder that a run cannot use, before any work: a file, a finished run, a folder
    holding anything efgcut did not record there as its own (`efgcut.io.folder`), or one that
    cannot be created or written."""
    folder = Path(folder)
    check_folder_path(folder, option)
    if folder.exists() and not folder.is_dir():
        raise FolderError(f"{option} {folder}: is a file, not a folder. Fix: name a new folder")
    if (folder / "summary.json").exists():
        raise FolderError(f"{option} {folder}: holds a finished run already. Fix: choose another folder or remove it")
    if folder.is_dir():
        other = foreign_names(folder)
        damaged = record_problem(folder)
        if other and damaged:
            raise FolderError(
                f"{option} {folder}: its record of the files efgcut wrote there ({RECORD_FILE}) is damaged "
                f"({damaged}), so efgcut cannot tell its own files from others and deletes none. Fix: name a new "
                "folder, or empty this one yourself"
            )
        if other:
            shown = ", ".join(other[:5]) + (" ..." if len(other) > 5 else "")
            raise FolderError(
                f"{option} {folder}: holds files that are not a run's ({shown}), which efgcut does not "
                "touch. Fix: name a new or empty folder"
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


def _create(folder: Path, unique: bool, option: str) -> tuple[Path, bool]:
    """(the folder, whether this call created it); with unique, a new folder whose name gets
    -2, -3, ... if the name is taken (mkdir is atomic: two runs never get the same one)."""
    base, k = folder, 1
    while True:
        try:
            folder.parent.mkdir(parents=True, exist_ok=True)
            folder.mkdir()
            return folder, True
        except FileExistsError:
            if not unique:
                return folder, False  # the user's folder: never removed
            k += 1
            folder = base.with_name(f"{base.name}-{k}")
        except OSError as err:
            raise FolderError(
                f"{option} {folder}: cannot be created or written ({err.strerror}). Fix: name a folder you can write to"
            ) from None


@contextmanager
def owned_run_folder(folder: Path, option: str = "--out", unique: bool = False) -> Iterator[OwnedFolder]:
    """The run's folder, created if needed and held for this process while the block runs: a
    second writer is refused naming this one. What an unfinished earlier run recorded there is
    removed first; an interrupted block (Ctrl-C, a signal) removes what it recorded, and the
    folder if it created it and nothing else is there. A failure (an exception) keeps what was
    written (run.log says why)."""
    folder, created = _create(Path(folder), unique, option)

    def busy(holder: str) -> FolderError:
        return FolderError(
            f"{option} {folder}: is in use by another efgcut run ({holder}). Fix: wait for it to finish, "
            "or name another folder"
        )

    with exclusive_lock(folder, busy):
        check_run_folder(folder, option)  # again, under the lock: another run may have finished there
        owned = OwnedFolder(folder)
        owned.remove_recorded()
        with _unfinished_removed(owned, created, folder):
            yield owned


@contextmanager
def _unfinished_removed(owned: OwnedFolder, created: bool, folder: Path) -> Iterator[None]:
    """What the body wrote is removed if it fails: results that cannot be written whole (a full
    disk) are no results, and the error says where; an interrupt (not an Exception) leaves nothing
    either. Other errors leave the files for the caller's record."""
    try:
        yield
    except OSError as err:
        _remove_unfinished(owned, created)
        raise _output_error(err, folder) from None
    except BaseException as err:
        if not isinstance(err, Exception):
            _remove_unfinished(owned, created)
        raise


def _remove_unfinished(owned: OwnedFolder, created: bool) -> None:
    """What an unfinished run recorded, and its folder if it created it and nothing else is there."""
    try:
        owned.remove_recorded()
        if created and not foreign_names(owned.folder):
            shutil.rmtree(owned.folder, ignore_errors=True)
    except OSError:  # pragma: no cover - the disk that failed the run may fail this too
        pass


def _output_error(err: OSError, folder: Path) -> OutputError:
    path = err.filename or folder
    return OutputError(
        f"cannot write {path}: {err.strerror or err}; the run's unfinished files in {folder} were removed. "
        "Fix: free space on that disk (or name a folder on another one with --out), check its permissions, "
        "and run again",
        path=str(path),
        errno=err.errno,
    )


class RunOutput(NamedTuple):
    result: SimulationResult
    summary: dict  # summary.json as written
    folder: Path


def run_case(
    case: CuttingCase,
    folder: Path,
    show_progress: bool = True,
    vtk: bool = True,
    figures: bool = True,
    unique: bool = False,
    animate: bool = False,
) -> RunOutput:
    """Build, simulate and write one case into folder (with unique: a new folder of that name or
    the next free -2, -3, ...), owned while it writes (`owned_run_folder`); summary.json last.
    animate: record every converged state for the film and write it (`efgcut.io.film`)."""
    t0 = time.perf_counter()
    folder = Path(folder)
    if not (unique and folder.exists()):  # a taken unique name goes to the next free one
        check_run_folder(folder)
    model = build_model(case)  # a set-up error leaves no folder behind
    frames = None
    if animate:
        from .io.film import FrameRecorder

        frames = FrameRecorder(model)
    with owned_run_folder(folder, unique=unique) as owned:
        return run_model(model, owned, t0, show_progress=show_progress, vtk=vtk, figures=figures, frames=frames)


class Cancelled(BaseException):
    """A run's caller asked it to stop (its `stop()` said so: the sweep that wanted the case is
    gone). A BaseException, like an interrupt: what the run wrote is removed, no failure recorded."""


def run_model(
    model,
    owned: OwnedFolder,
    t0: float | None = None,
    show_progress: bool = False,
    vtk: bool = True,
    figures: bool = True,
    stop: Callable[[], bool] | None = None,
    frames=None,
) -> RunOutput:
    """Simulate a built model and write its files into the folder its caller owns, run.log first
    and summary.json last. stop(), if given, is asked after every increment; when it answers True
    the run raises Cancelled. t0 is when the run started (its set-up included). frames: a
    `efgcut.io.film.FrameRecorder` told of every converged state, whose record and film are
    written with the run."""
    t0 = time.perf_counter() if t0 is None else t0
    case = model.case
    log_path = owned.record("run.log")
    with naming(log_path), open(log_path, "w", encoding="utf-8") as log:

        def emit(line: str) -> None:
            log.write(line + "\n")
            log.flush()

        for line in log_header(model):
            emit(line)
        try:
            result = _simulate(model, emit, show_progress, stop, frames.add if frames else None)
        except SolverError as err:
            emit(f"# failed: {err}")
            raise _with_settings(err, case) from None
        except Exception as err:
            emit(f"# failed: {err}")
            raise
        for line in log_footer(result):
            emit(line)
    data = write_run(
        result, owned.folder, time.perf_counter() - t0, vtk=vtk, figures=figures, record=owned.record, frames=frames
    )
    return RunOutput(result, data, owned.folder)


#: How often a claim waits for the process that holds a case's folder (s).
CLAIM_POLL_S = 0.5


@contextmanager
def claimed_folder(folder: Path, wanted: Callable[[], bool]) -> Iterator[OwnedFolder | None]:
    """A sweep's case folder (created if needed), claimed for this process: held by the lock of a
    run's folder (`owned_run_folder`) while the block runs, so that two processes never write one
    case. If a live process holds it (a task of an earlier sweep that was killed and has not
    noticed yet), this waits for it to let go, as long as wanted() says the case is still wanted,
    and yields None if it is not any more; a holder that died released the lock with its death,
    so its claim is retaken at once. As in a run's folder, an interrupted block (a signal,
    Cancelled) removes what it recorded, and the folder if it created it and nothing else is
    there; an OSError (a full disk) does the same and is raised as OutputError naming the path."""
    folder = Path(folder)
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        folder.mkdir()
        created = True
    except FileExistsError:
        created = False
    except OSError as err:
        raise _output_error(err, folder) from None

    class Held(Exception):
        pass

    with ExitStack() as stack:
        while not _try_lock(stack, folder, Held):
            if not wanted():
                break
            time.sleep(CLAIM_POLL_S)
        else:
            owned = OwnedFolder(folder)
            with _unfinished_removed(owned, created, folder):
                yield owned
            return
    yield None


def _try_lock(stack: ExitStack, folder: Path, held: type[Exception]) -> bool:
    try:
        stack.enter_context(exclusive_lock(folder, held))
    except held:
        return False
    return True


def simulate_case(model, progress=None, log=None) -> SimulationResult:
    """simulate(model), with a failed factorisation naming the settings that likely caused it."""
    try:
        return simulate(model, progress=progress, log=log)
    except SolverError as err:
        raise _with_settings(err, model.case) from None


def _simulate(
    model, emit, show_progress: bool, stop: Callable[[], bool] | None = None, observe=None
) -> SimulationResult:
    """simulate(model) with a progress bar; stop() asked after every converged state (True: raise
    Cancelled), observe(state, row) told of each."""
    case = model.case

    def check(state, row) -> None:
        if stop is not None and stop():
            raise Cancelled()
        if observe is not None:
            observe(state, row)

    if not show_progress:
        return simulate(model, progress=check if (stop or observe) else None, log=emit)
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

        def show(s, row) -> None:
            check(s, row)
            bar.update(task, completed=s.advance, fc=s.forces[0], ft=s.forces[1])

        result = simulate(model, progress=show, log=emit)
        if case.multi_chip:
            bar.update(task, total=result.final.advance, completed=result.final.advance)
        else:
            bar.update(task, completed=total if result.chip_complete else result.final.advance)
    return result


def _with_settings(err: SolverError, case: CuttingCase) -> SolverError:
    """A failed factorisation of this model is most often an under-integrated stiffness (one
    integration point per cell leaves zero-energy modes) or a support too small for the cloud (the
    stiffness is then singular or indefinite): name the likely settings, in that order, next to the
    solver's own message."""
    text = str(err)
    if "d_max" in text or "quadrature_order" in text:
        return err
    causes = []
    if case.quadrature_order < 2:
        causes.append(
            f"setting 'quadrature_order' = {case.quadrature_order}, which under-integrates the stiffness "
            "(one point per cell cannot hold a cell's deformation modes: use 2 or more)"
        )
    if case.d_max < 1.5 or not causes:
        causes.append(f"setting 'd_max' (--dmax) = {case.d_max:g}, too small for the cloud (use 1.5 to 2)")
    causes.append(f"linear_solver = '{case.linear_solver}' (try 'superlu')")
    return SolverError(f"{text.rstrip('.')}. With these settings the likely causes are " + ", or ".join(causes))


def animate_run(folder: Path, fps: float = 8.0, every_um: float | None = None) -> tuple[list[Path], int]:
    """Draw the film of a finished run again from its frames.npz (`efgcut animate RUN_DIR`):
    (the files written, recorded as the run's own, and the number of frames)."""
    from .io.film import FRAMES_FILE, Frames, write_film, writers

    folder = Path(folder)
    if not folder.is_dir():
        raise FolderError(f"{folder}: is not a folder. Fix: give the folder of a run (`efgcut run` prints it)")
    if not (folder / "summary.json").is_file():
        raise FolderError(
            f"{folder}: is not a finished run (it has no summary.json). Fix: give the folder of a finished "
            "`efgcut run`, or run the case with `efgcut run --animate`"
        )
    if not (folder / FRAMES_FILE).is_file():
        raise FolderError(
            f"{folder}: the run kept no frames ({FRAMES_FILE}), which a run records only when asked. "
            "Fix: run the case again with `efgcut run --animate`"
        )
    frames = Frames.load(folder / FRAMES_FILE)

    def busy(holder: str) -> FolderError:
        return FolderError(f"{folder}: is in use by another efgcut process ({holder}). Fix: wait for it to finish")

    with exclusive_lock(folder, busy):
        owned = OwnedFolder(folder)
        paths = {name: owned.record(name) for name in writers()}
        n = write_film(frames, paths, fps=fps, every_um=every_um)
    return list(paths.values()), n
