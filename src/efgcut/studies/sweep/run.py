"""run_sweep: every pending case of a sweep, the longest first, on local processes or a Dask
cluster, with results.csv rebuilt after each finished case."""

from __future__ import annotations

import os
import time
import traceback
from pathlib import Path

from ...cutting.results import csv_values
from ...errors import EfgcutError, FolderError
from ...io.atomic import remove_stale_temporaries, write_json_atomic
from ...io.folder import check_folder_path
from ...runner import sweep_folder_above
from ..grid import Sweep
from .cluster import connect, run_on_cluster
from .local import WorkerDied, run_locally
from .store import case_status, collect, event, prepare_store, sweep_lock, write_results


def expected_cost(settings: dict) -> float:
    """A relative run-time estimate, used only to start the longest cases first (a sweep's wall
    time is at least its longest case; started last, that case would run alone at the end): the
    run time that `efgcut.cutting.resources.estimate` expects of the case (its nodes, fibre angle,
    support, quadrature and chips; docs/benchmarks.md)."""
    from ...cutting.config import make_case
    from ...cutting.resources import estimate

    return estimate(make_case(**settings))["hours"]


def run_one(settings: dict, folder: str, vtk: bool = False) -> dict:
    """Run one case into folder (in a worker process); never raises for a case's own failure."""
    from ...cutting.config import make_case
    from ...runner import run_case  # deferred: reading a store need not import the model and the solvers

    folder = Path(folder)
    out, cid = folder.parent.parent, folder.name
    t0 = time.perf_counter()
    event(out, f"start {cid}")
    try:
        (folder / "error.json").unlink(missing_ok=True)
        data = run_case(make_case(**settings), folder, show_progress=False, vtk=vtk).summary
        event(out, f"done {cid}")
        return {"status": "done", **csv_values(data)}
    except Exception as err:  # a failed case is recorded, the sweep goes on
        message = str(err) if isinstance(err, EfgcutError) else f"{type(err).__name__}: {err}"
        record = {
            "status": "failed",
            "error": message,
            "wall_time_s": time.perf_counter() - t0,
            "traceback": None if isinstance(err, EfgcutError) else traceback.format_exc(),
        }
        folder.mkdir(parents=True, exist_ok=True)
        write_json_atomic(folder / "error.json", record)
        event(out, f"failed {cid}")
        return record


def run_sweep(
    out: Path,
    sweep: Sweep,
    jobs: int | None = None,
    scheduler: str | None = None,
    vtk: bool = False,
    retry_failed: bool = False,
    on_progress=None,
    on_note=None,
) -> list[dict]:
    """Run every pending case; returns the rows of results.csv. on_progress(counts) hears of the
    cases total, done, failed, running and skipped as they change; on_note(text) of damaged case
    records discarded (those cases run again)."""
    out = Path(out)
    sweep.check_size()
    check_folder_path(out)
    root = sweep_folder_above(Path(os.path.realpath(out)).parent)
    if root is not None:
        raise FolderError(
            f"--out {out}: is inside the sweep folder {root}, whose case folders that sweep manages. "
            "Fix: name a folder outside it"
        )
    # connected first: an unreachable scheduler is a set-up error and leaves no folder behind
    client = connect(scheduler) if scheduler else None
    try:
        with sweep_lock(out):
            remove_stale_temporaries(out)
            cases = prepare_store(out, sweep, on_note)
            return _run(out, cases, client, jobs, vtk, retry_failed, on_progress)
    finally:
        if client is not None:
            client.close()


class _Progress:
    """The counts on_progress hears; results.csv rebuilt after every finished case."""

    def __init__(self, out: Path, counts: dict, on_progress):
        self.out, self.counts, self.on_progress, self.slots = out, counts, on_progress, 1

    def started(self, slots: int, submitted: int) -> None:
        self.slots = slots
        self.counts["running"] = min(slots, submitted)
        self._tell()

    def finished(self, record: dict) -> None:
        c = self.counts
        c["done" if record["status"] == "done" else "failed"] += 1
        c["running"] = min(self.slots, c["total"] - c["done"] - c["failed"])
        write_results(self.out)
        self._tell()

    def _tell(self) -> None:
        if self.on_progress:
            self.on_progress(dict(self.counts))


def _run(out, cases, client, jobs, vtk, retry_failed, on_progress) -> list[dict]:
    status = {c["id"]: case_status(out, c["id"]) for c in cases}
    todo = [c for c in cases if status[c["id"]] == "pending" or (retry_failed and status[c["id"]] == "failed")]
    todo.sort(key=lambda c: -expected_cost(c["settings"]))
    counts = {
        "total": len(cases),
        "done": sum(v == "done" for v in status.values()),
        "failed": sum(v == "failed" for v in status.values()) if not retry_failed else 0,
        "running": 0,
        "skipped": len(cases) - len(todo),
    }
    write_results(out)
    if not todo:
        return collect(out)
    progress = _Progress(out, counts, on_progress)
    args = [(c["id"], (c["settings"], str(out / "cases" / c["id"]), vtk)) for c in todo]
    try:
        if client is not None:
            run_on_cluster(client, run_one, args, progress.started, progress.finished)
        else:
            workers = max(1, jobs or os.cpu_count() or 1)
            started = lambda n: progress.started(workers, n)  # noqa: E731
            run_locally(run_one, [a for _, a in args], workers, started, progress.finished)
    except WorkerDied:
        write_results(out)
        raise EfgcutError(
            f"a worker process died (killed, or out of memory) while the sweep in {out} ran; "
            "its finished cases are kept. Fix: repeat the command to resume (with fewer "
            "--jobs if memory ran out)"
        ) from None
    except BaseException:
        write_results(out)
        raise
    return collect(out)
