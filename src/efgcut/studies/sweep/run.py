"""run_sweep: every pending case of a sweep, the longest first, on local processes or a Dask
cluster. Each case's folder is claimed by the process that runs it (`efgcut.runner.claimed_folder`)
before anything is written there; results.csv gets one row appended per finished case
(`store.ResultsFile`)."""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path

from ...cutting.results import csv_values
from ...errors import EfgcutError, FolderError, OutputError
from ...io.atomic import remove_stale_temporaries, write_json_atomic
from ...io.folder import LOCK_FILE, check_folder_path
from ...runner import Cancelled, claimed_folder, run_model, sweep_folder_above
from ..grid import Sweep
from .cluster import ClusterGone, connect, run_on_cluster
from .local import WorkerDied, check_jobs, run_locally
from .store import ResultsFile, _read_json, event, prepare_store, sweep_lock, write_results

#: What a case's record says of it: finished (done, failed), or not (cancelled: its sweep gave it
#: up; stopped: its results could not be written, a full disk, which is no property of the case).
FINISHED = ("done", "failed")


def expected_cost(settings: dict) -> float:
    """A relative run-time estimate, used only to start the longest cases first (a sweep's wall
    time is at least its longest case; started last, that case would run alone at the end): the
    run time that `efgcut.cutting.resources.estimate` expects of the case (its nodes, fibre angle,
    support, quadrature and chips; docs/benchmarks.md)."""
    from ...cutting.config import make_case
    from ...cutting.resources import estimate

    return estimate(make_case(**settings))["hours"]


def run_one(settings: dict, folder: str, vtk: bool = False, owner: str | None = None) -> dict:
    """Run one case into its folder (an absolute path; in a worker process) and return its record:
    status "done" or "failed" (the case's own failure, kept in error.json), "cancelled" (the sweep
    that sent it, named by owner, the text of its lock, is gone or gave it up: nothing is kept) or
    "stopped" (its results could not be written). Never raises for any of these."""
    folder = Path(folder)
    return {"case_id": folder.name, **_run_one(settings, folder, vtk, owner)}


def _run_one(settings: dict, folder: Path, vtk: bool, owner: str | None) -> dict:
    out, cid = folder.parent.parent, folder.name
    wanted = still_wanted(out, owner)
    try:
        if not wanted():
            return {"status": "cancelled"}
        with claimed_folder(folder, wanted) as owned:
            if owned is None:
                return {"status": "cancelled"}
            return _run_claimed(settings, owned, out, cid, vtk, wanted)
    except Cancelled:
        return {"status": "cancelled"}
    except OutputError as err:  # the run's own message tells a user of `efgcut run` what to do
        why = os.strerror(err.errno) if err.errno else "it failed"
        return {"status": "stopped", "error": f"cannot write {err.path}: {why} (the case's unfinished files removed)"}
    except OSError as err:  # the events log or error.json could not be written
        return {"status": "stopped", "error": f"cannot write {err.filename or out}: {err.strerror or err}"}


def _run_claimed(settings: dict, owned, out: Path, cid: str, vtk: bool, wanted: Callable[[], bool]) -> dict:
    from ...cutting.config import make_case
    from ...cutting.model import build_model  # deferred: reading a store need not import the model

    folder = owned.folder
    done = _read_json(folder / "summary.json")
    if isinstance(done, dict):  # finished by an earlier holder of the claim: not run again
        return {"status": "done", **csv_values(done)}
    owned.remove_recorded()  # what an unfinished earlier attempt wrote, its error.json included
    (folder / "error.json").unlink(missing_ok=True)
    event(out, f"start {cid}")
    t0 = time.perf_counter()
    try:
        model = build_model(make_case(**settings))
        if not wanted():
            raise Cancelled()
        run_model(model, owned, t0, vtk=vtk, stop=lambda: not wanted())
    except Cancelled:
        event(out, f"cancelled {cid}")
        raise
    except (OutputError, OSError):
        raise
    except Exception as err:  # a failed case is recorded, the sweep goes on
        message = str(err) if isinstance(err, EfgcutError) else f"{type(err).__name__}: {err}"
        record = {
            "status": "failed",
            "error": message,
            "wall_time_s": time.perf_counter() - t0,
            "traceback": None if isinstance(err, EfgcutError) else traceback.format_exc(),
        }
        write_json_atomic(owned.record("error.json"), record)
        event(out, f"failed {cid}")
        return record
    event(out, f"done {cid}")
    return {"status": "done", **csv_values(_read_json(folder / "summary.json") or {})}


def still_wanted(out: Path, owner: str | None) -> Callable[[], bool]:
    """Whether the sweep that sent a case still wants it: the sweep folder's lock still names
    that sweep (owner: its text; a resumed sweep names itself there, so the tasks of a killed one
    stop), and on a Dask worker, the case's task is not cancelled (Ctrl-C of the sweep, or its
    client gone: Dask cannot stop a running task, the task has to stop itself)."""
    lock = Path(out) / LOCK_FILE

    def wanted() -> bool:
        if owner is not None:
            try:
                if lock.read_text(encoding="utf-8", errors="replace").strip() != owner:
                    return False
            except OSError:
                return False
        return not _dask_task_cancelled()

    return wanted


def _dask_task_cancelled() -> bool:
    if "distributed" not in sys.modules:  # not on a Dask worker (a local process imports none)
        return False
    from distributed import get_worker

    try:
        worker = get_worker()
    except ValueError:
        return False
    task = worker.state.tasks.get(worker.get_current_task())
    return task is None or task.state in ("cancelled", "released", "forgotten")


def run_sweep(
    out: Path,
    sweep: Sweep,
    jobs: int | None = None,
    scheduler: str | None = None,
    vtk: bool = False,
    retry_failed: bool = False,
    on_progress=None,
    work: Callable[..., dict] = run_one,
    timings: dict | None = None,
    on_note=None,
) -> list[dict]:
    """Run every pending case; returns the rows of results.csv. on_progress(counts) hears of the
    cases total, done, failed, running and skipped as they change; on_note(text) of damaged case
    records discarded (those cases run again). work(settings, folder, vtk, owner) runs one case in
    a worker and returns its record (`run_one`; a stand-in for a benchmark); timings, if given,
    gets results_csv_s, the seconds spent maintaining results.csv."""
    out = Path(out)
    check_jobs(jobs)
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
            plan = _Plan(out, cases, jobs, vtk, retry_failed, work)
            try:
                return plan.run(client, on_progress)
            finally:
                plan.results.close()
                if timings is not None:
                    timings["results_csv_s"] = plan.results.seconds
    finally:
        if client is not None:
            _close(client)


def _close(client) -> None:
    import threading

    thread = threading.Thread(target=client.close, daemon=True, name="efgcut-dask-close")
    thread.start()
    thread.join(5.0)


class _Stop(Exception):
    """A case's results could not be written: the sweep stops, resumably."""


class _Plan:
    """The cases of one sweep to run, the counts on_progress hears, and results.csv."""

    def __init__(self, out: Path, cases: list[dict], jobs, vtk: bool, retry_failed: bool, work):
        self.out, self.jobs, self.vtk, self.work = out, jobs, vtk, work
        self.results = ResultsFile(out)  # rebuilt once, at the start or the resume
        status = {row["case_id"]: row["status"] for row in self.results.rows}
        self.todo = [c for c in cases if status[c["id"]] == "pending" or (retry_failed and status[c["id"]] == "failed")]
        self.todo.sort(key=lambda c: -expected_cost(c["settings"]))
        self.counts = {
            "total": len(cases),
            "done": sum(v == "done" for v in status.values()),
            "failed": sum(v == "failed" for v in status.values()) if not retry_failed else 0,
            "running": 0,
            "skipped": len(cases) - len(self.todo),
        }
        self.slots, self.on_progress = 1, None
        # the tasks compare this with the lock to know that their sweep still wants them
        self.owner = (out / LOCK_FILE).read_text(encoding="utf-8", errors="replace").strip()

    def run(self, client, on_progress) -> list[dict]:
        self.on_progress = on_progress
        if not self.todo:
            self.results.write_whole()
            return self.results.rows
        root = self.out.resolve()  # workers may run elsewhere: paths they are sent are absolute
        args = [(c["id"], (c["settings"], str(root / "cases" / c["id"]), self.vtk, self.owner)) for c in self.todo]
        try:
            self._dispatch(client, args)
        except BaseException as err:
            self._rebuild_quietly()
            raise self._stopped(err) from None
        self.results.write_whole()
        return self.results.rows

    def _dispatch(self, client, args) -> None:
        if client is not None:
            run_on_cluster(client, self.work, args, self.started, self.finished)
        else:
            workers = max(1, min(self.jobs or os.cpu_count() or 1, len(args)))  # no more than cases
            started = lambda n: self.started(workers, n)  # noqa: E731
            run_locally(self.work, [a for _, a in args], workers, started, self.finished)

    def _stopped(self, err: BaseException) -> BaseException:
        """The message of a sweep that stopped before its end (or the exception as it came)."""
        kept = f"its finished cases are kept in {self.out}"
        if isinstance(err, WorkerDied):
            return EfgcutError(
                f"a worker process died (killed, or out of memory) while the sweep in {self.out} ran; {kept}. "
                "Fix: repeat the command to resume (with fewer --jobs if memory ran out)"
            )
        if isinstance(err, ClusterGone):
            return EfgcutError(
                f"the sweep stopped: {err}; {kept}, the others run when it is resumed. Fix: start the scheduler "
                "and its workers (`dask scheduler`, `dask worker ADDRESS`) and repeat the command to resume"
            )
        if isinstance(err, OSError):  # results.csv or the events log could not be written
            err = _Stop(f"cannot write {err.filename or self.out}: {err.strerror or err}")
        if isinstance(err, _Stop):
            return EfgcutError(
                f"the sweep stopped: {err}; {kept}, and that case runs again when it is resumed. "
                "Fix: free space on that disk and repeat the command to resume"
            )
        return err

    def _rebuild_quietly(self) -> None:
        """results.csv of a stopped sweep, from the case folders: a worker may have finished a case
        that this process did not hear of before it stopped the workers."""
        try:
            write_results(self.out)
        except Exception:  # the disk that stopped the sweep, a damaged folder: the resume rebuilds it
            pass

    def started(self, slots: int, submitted: int) -> None:
        self.slots = slots
        self.counts["running"] = min(slots, submitted)
        self._tell()

    def finished(self, record: dict) -> None:
        status = record["status"]
        if status == "stopped":
            raise _Stop(record["error"])
        if status in FINISHED:
            self.results.add(record["case_id"], status, record)
            self.counts[status] += 1
        c = self.counts
        c["running"] = min(self.slots, c["total"] - c["done"] - c["failed"])
        self._tell()

    def _tell(self) -> None:
        if self.on_progress:
            self.on_progress(dict(self.counts))
