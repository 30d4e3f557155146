"""Running a sweep: a results store that survives kill -9, a process pool or a Dask cluster.

Store layout (--out DIR):
    sweep.json          the sweep's definition and its cases (written once, atomically)
    cases/<id>/         one run's files; summary.json (written last) marks a finished case,
                        error.json a failed one
    results.csv         one row per case, rebuilt atomically after every finished case
A case without summary.json or error.json is pending, so a rerun of the same command resumes;
a folder holding a different sweep is refused.
"""

from __future__ import annotations

import json
import os
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path

from .. import __version__
from ..errors import EfgcutError
from ..io.atomic import write_csv_atomic, write_json_atomic
from .grid import Sweep, case_id

SWEEP_FILE = "sweep.json"
RESULT_KEYS = ("cutting_force", "thrust_force", "peak_cutting_force", "peak_thrust_force", "chip_complete",
               "tool_advance_at_chip", "n_nodes", "n_increments", "wall_time_s")


def _normalise(obj):
    return json.loads(json.dumps(obj, sort_keys=True))


def prepare_store(out: Path, sweep: Sweep) -> list[dict]:
    """Create or check the store; returns [{'id', 'settings'}] for every case."""
    out = Path(out)
    cases = [{"id": case_id(s), "settings": s} for s in sweep.cases()]
    definition = _normalise(sweep.definition())
    path = out / SWEEP_FILE
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise EfgcutError(f"--out {out}: {SWEEP_FILE} is unreadable ({err}); use another folder") from None
        if _normalise(old.get("definition")) != definition:
            raise EfgcutError(f"--out {out} holds a different sweep (axes {old.get('definition', {}).get('axes')}); "
                              "results are not mixed. Use another folder, or repeat that sweep's command to resume it")
        return old["cases"]
    if out.exists() and any(out.iterdir()):
        raise EfgcutError(f"--out {out} is not empty and holds no sweep; use a new or empty folder")
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(path, {"efgcut_version": __version__, "definition": definition, "cases": cases})
    return cases


def expected_cost(settings: dict) -> float:
    """A relative run-time estimate, used only to start the longest cases first (a sweep's wall
    time is at least its longest case; started last, that case would run alone at the end).
    Measured at the default settings (one thread): time grows about as nodes^1.1; fibres near the
    cutting direction fail in long shear cascades (~950 re-equilibrations at theta = 0, about 20 x
    the 2.5-3 s of theta 30-90; theta 15 about 2 x)."""
    from ..cutting.config import CuttingCase

    defaults = CuttingCase.model_fields
    nodes = float(settings.get("nodes", defaults["nodes"].default))
    theta = abs(float(settings.get("fibre_angle_deg", defaults["fibre_angle_deg"].default))) % 180.0
    theta = min(theta, 180.0 - theta)
    cascade = 20.0 if theta < 7.5 else 2.0 if theta < 22.5 else 1.0
    return cascade * (nodes / 9288.0) ** 1.1


def case_status(out: Path, cid: str) -> str:
    folder = Path(out) / "cases" / cid
    if (folder / "summary.json").exists():
        return "done"
    if (folder / "error.json").exists():
        return "failed"
    return "pending"


def run_one(settings: dict, folder: str, vtk: bool = False) -> dict:
    """Run one case into folder (in a worker process); never raises for a case's own failure."""
    from ..cutting.config import make_case
    from ..cutting.run import run_case

    folder = Path(folder)
    t0 = time.perf_counter()
    try:
        (folder / "error.json").unlink(missing_ok=True)
        _, data = run_case(make_case(**settings), folder, show_progress=False, vtk=vtk)
        return {"status": "done", **{k: data[k] for k in RESULT_KEYS}}
    except Exception as err:  # a failed case is recorded, the sweep goes on
        message = str(err) if isinstance(err, EfgcutError) else f"{type(err).__name__}: {err}"
        record = {"status": "failed", "error": message, "wall_time_s": time.perf_counter() - t0,
                  "traceback": None if isinstance(err, EfgcutError) else traceback.format_exc()}
        folder.mkdir(parents=True, exist_ok=True)
        write_json_atomic(folder / "error.json", record)
        return record


def collect(out: Path) -> list[dict]:
    """One row per case: its swept settings, status and results."""
    out = Path(out)
    meta = json.loads((out / SWEEP_FILE).read_text())
    axes = list(meta["definition"]["axes"])
    rows = []
    for case in meta["cases"]:
        row = {"case_id": case["id"], **{k: case["settings"].get(k) for k in axes}}
        folder = out / "cases" / case["id"]
        status = case_status(out, case["id"])
        row["status"] = status
        data = {}
        if status == "done":
            data = json.loads((folder / "summary.json").read_text())
        elif status == "failed":
            data = json.loads((folder / "error.json").read_text())
        for k in RESULT_KEYS:
            row[k] = data.get(k)
        row["error"] = data.get("error", "")
        rows.append(row)
    return rows


def write_results(out: Path) -> list[dict]:
    rows = collect(out)
    write_csv_atomic(Path(out) / "results.csv", rows)
    return rows


@contextmanager
def _single_threaded_children():
    """Workers share the cores: one BLAS/MKL thread each (spawned children read these at start)."""
    names = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
    saved = {n: os.environ.get(n) for n in names}
    for n in names:
        os.environ[n] = "1"
    try:
        yield
    finally:
        for n, v in saved.items():
            if v is None:
                os.environ.pop(n, None)
            else:
                os.environ[n] = v


def connect(scheduler: str, timeout_s: float = 5.0):
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise EfgcutError("--scheduler needs the 'distributed' package: pip install distributed") from None
    try:
        return Client(scheduler, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as err:
        raise EfgcutError(f"cannot reach the Dask scheduler at {scheduler} within {timeout_s:g} s ({type(err).__name__}). "
                          "Check the address and that the scheduler is running") from None


def run_sweep(out: Path, sweep: Sweep, jobs: int | None = None, scheduler: str | None = None, vtk: bool = False,
              retry_failed: bool = False, on_progress=None) -> list[dict]:
    """Run every pending case; returns the rows of results.csv."""
    out = Path(out)
    client = connect(scheduler) if scheduler else None
    cases = prepare_store(out, sweep)
    todo = [c for c in cases if case_status(out, c["id"]) == "pending"
            or (retry_failed and case_status(out, c["id"]) == "failed")]
    todo.sort(key=lambda c: -expected_cost(c["settings"]))
    counts = {"total": len(cases), "done": sum(case_status(out, c["id"]) == "done" for c in cases),
              "failed": sum(case_status(out, c["id"]) == "failed" for c in cases) if not retry_failed else 0,
              "running": 0, "skipped": len(cases) - len(todo)}
    write_results(out)
    if not todo:
        if client:
            client.close()
        return collect(out)

    slots = [1]

    def finished(record):
        counts["done" if record["status"] == "done" else "failed"] += 1
        remaining = counts["total"] - counts["done"] - counts["failed"]
        counts["running"] = min(slots[0], remaining)
        write_results(out)
        if on_progress:
            on_progress(dict(counts))

    folders = {c["id"]: str(out / "cases" / c["id"]) for c in todo}
    if client is not None:
        from distributed import as_completed as dask_completed

        slots[0] = max(1, sum(client.nthreads().values()))
        try:
            futures = [client.submit(run_one, c["settings"], folders[c["id"]], vtk, pure=False, key=f"efgcut-{c['id']}",
                                     priority=len(todo) - rank)
                       for rank, c in enumerate(todo)]
            counts["running"] = min(slots[0], len(futures))
            if on_progress:
                on_progress(dict(counts))
            for fut in dask_completed(futures):
                finished(fut.result())
        finally:
            client.close()
    else:
        workers = max(1, jobs or os.cpu_count() or 1)
        slots[0] = workers
        import multiprocessing as mp

        with _single_threaded_children(), ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(run_one, c["settings"], folders[c["id"]], vtk) for c in todo]
            counts["running"] = min(workers, len(futures))
            if on_progress:
                on_progress(dict(counts))
            for fut in as_completed(futures):
                finished(fut.result())
    return collect(out)
