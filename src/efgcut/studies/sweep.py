"""Running a sweep: a results store that survives kill -9, a process pool or a Dask cluster.

Store layout (--out DIR):
    sweep.json          the sweep's definition and its cases (written once, atomically)
    cases/<id>/         one run's files; summary.json (written last) marks a finished case,
                        error.json a failed one
    results.csv         one row per case, rebuilt atomically after every finished case
    events.log          one line per case started, done or failed, with the worker's PID
    .lock               held (flock) by the running sweep; names its PID
A case without summary.json or error.json is pending, so a rerun of the same command resumes;
a folder holding a different sweep, or in use by a live sweep, is refused. Workers die with the
sweep (kill -9 included), so a resumed sweep never runs a case that an orphan still runs.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import threading
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path

from .._version import __version__
from ..errors import EfgcutError, FolderError
from ..io.atomic import remove_stale_temporaries, write_csv_atomic, write_json_atomic
from .grid import Sweep, case_id

SWEEP_FILE = "sweep.json"
LOCK_FILE = ".lock"
EVENTS_FILE = "events.log"
RESULT_KEYS = (
    "cutting_force",
    "thrust_force",
    "peak_cutting_force",
    "peak_thrust_force",
    "chip_complete",
    "tool_advance_at_chip",
    "n_nodes",
    "n_increments",
    "wall_time_s",
    # consecutive chips: how many were cut, the mean and RMS forces after the first (None when
    # fewer than two were cut, or in the summary of a run that predates them) and why the run stopped
    "n_chips",
    "mean_cutting_force",
    "mean_thrust_force",
    "rms_cutting_force",
    "rms_thrust_force",
    "stop_reason",
)


#: Force columns of results.csv that must read as numbers where they are filled in (an older
#: results.csv may lack the later ones).
NUMBER_KEYS = (
    "cutting_force",
    "thrust_force",
    "peak_cutting_force",
    "peak_thrust_force",
    "mean_cutting_force",
    "mean_thrust_force",
    "rms_cutting_force",
    "rms_thrust_force",
)

#: Columns of results.csv taken from nested entries of a case's summary.json.
NESTED_RESULT_KEYS = {"subsurface_damage_max_mm": ("subsurface_damage_depth_mm", "any", "max_mm")}


def result_values(data: dict) -> dict:
    """The results.csv columns of a case's summary (None for what an older summary lacks)."""
    out = {k: data.get(k) for k in RESULT_KEYS}
    for column, path in NESTED_RESULT_KEYS.items():
        value = data
        for key in path:
            value = value.get(key) if isinstance(value, dict) else None
        out[column] = value
    return out


def _normalise(obj):
    return json.loads(json.dumps(obj, sort_keys=True))


def _read_json(path: Path):
    """The JSON in path, or None if it is missing, torn or not JSON (a damaged file is no result)."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None


def _check_shape(meta, path: Path) -> None:
    """sweep.json as written by prepare_store, or a message naming the file."""

    def fail(what):
        raise FolderError(
            f"{path}: is not an efgcut sweep file ({what}). Fix: use another --out folder, or remove "
            f"{SWEEP_FILE} to start the sweep there afresh"
        )

    if not isinstance(meta, dict):
        fail("not a JSON object")
    definition = meta.get("definition")
    if (
        not isinstance(definition, dict)
        or not isinstance(definition.get("axes"), dict)
        or not isinstance(definition.get("base", {}), dict)
    ):
        fail("no 'definition' with 'axes' and 'base' tables")
    cases = meta.get("cases")
    if not isinstance(cases, list) or not all(
        isinstance(c, dict) and isinstance(c.get("id"), str) and isinstance(c.get("settings"), dict) for c in cases
    ):
        fail("no 'cases' list of {'id', 'settings'}")
    if any(not c["id"] or "/" in c["id"] or c["id"].startswith(".") for c in cases):
        fail("a case id is not a folder name")


def read_sweep_file(out: Path) -> dict:
    path = Path(out) / SWEEP_FILE
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FolderError(
            f"{path}: is unreadable ({err}). Fix: use another --out folder, or remove {SWEEP_FILE} "
            "to start the sweep there afresh"
        ) from None
    _check_shape(meta, path)
    return meta


def prepare_store(out: Path, sweep: Sweep) -> list[dict]:
    """Create or check the store (the caller holds its lock); returns [{'id', 'settings'}] for every case."""
    out = Path(out)
    cases = [{"id": case_id(s), "settings": s} for s in sweep.cases()]
    definition = _normalise(sweep.definition())
    path = out / SWEEP_FILE
    if path.exists():
        old = read_sweep_file(out)
        if _normalise(old.get("definition")) != definition:
            raise FolderError(
                f"--out {out} holds a different sweep (axes {old['definition'].get('axes')}); "
                "results are not mixed. Fix: use another folder, or repeat that sweep's command to resume it"
            )
        _discard_damaged_results(out, old["cases"])
        return old["cases"]
    foreign = [p.name for p in out.iterdir() if p.name != LOCK_FILE and not _is_temporary(p)]
    if foreign:
        raise FolderError(
            f"--out {out} is not empty and holds no sweep ({', '.join(sorted(foreign)[:5])}). "
            "Fix: use a new or empty folder"
        )
    write_json_atomic(path, {"efgcut_version": __version__, "definition": definition, "cases": cases})
    return cases


def _is_temporary(path: Path) -> bool:
    return path.name.startswith(".") and path.name.endswith(".tmp")


def _discard_damaged_results(out: Path, cases: list[dict]) -> None:
    """A summary.json or error.json that does not parse (damaged after the fact: they are written
    atomically) is no result: removed, so that its case runs again."""
    for c in cases:
        for name in ("summary.json", "error.json"):
            path = Path(out) / "cases" / c["id"] / name
            if path.exists() and not isinstance(_read_json(path), dict):
                path.unlink()


@contextmanager
def sweep_lock(out: Path):
    """Hold the sweep folder for this process. flock is released by the OS when the holder dies,
    so a killed sweep never blocks its resume; a second live sweep is refused by name and PID."""
    import fcntl

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FolderError(f"--out {out}: is a file, not a folder. Fix: name a new folder")
    created = not out.exists()
    new_lock = not (out / LOCK_FILE).exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        raise FolderError(
            f"--out {out}: cannot be created or written ({err.strerror}). Fix: name a folder you can write to"
        ) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            raise FolderError(
                f"--out {out} is in use by a running sweep ({holder}). Fix: wait for it to finish, "
                "or stop it (its finished cases are kept) and repeat the command"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}, started {time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode(), 0)
        try:
            yield
        except BaseException:
            # a sweep that stopped before writing its definition leaves nothing behind: not its
            # folder, nor its lock file in a folder that was refused
            if not (out / SWEEP_FILE).exists():
                if created:
                    shutil.rmtree(out, ignore_errors=True)
                elif new_lock:
                    (out / LOCK_FILE).unlink(missing_ok=True)
            raise
    finally:
        os.close(fd)


def _event(out: Path, text: str) -> None:
    """One line of the sweep's events log: who started and finished which case (a single small
    O_APPEND write, so lines of concurrent workers never interleave)."""
    line = f"{time.strftime('%Y-%m-%d %H:%M:%S')} pid {os.getpid()} {text}\n".encode()
    fd = os.open(Path(out) / EVENTS_FILE, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line)
    finally:
        os.close(fd)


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
    # each chip after the first costs about as much again (it forms in broken material: fewer
    # re-equilibrations, more contact changes)
    chips = settings.get("chips")
    extra = (min(int(chips), 20) - 1) if chips else (5 if settings.get("cut_length_mm") else 0)
    return cascade * (nodes / 9288.0) ** 1.1 * (1 + extra)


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
    out, cid = folder.parent.parent, folder.name
    t0 = time.perf_counter()
    _event(out, f"start {cid}")
    try:
        (folder / "error.json").unlink(missing_ok=True)
        _, data = run_case(make_case(**settings), folder, show_progress=False, vtk=vtk)
        _event(out, f"done {cid}")
        return {"status": "done", **result_values(data)}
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
        _event(out, f"failed {cid}")
        return record


def collect(out: Path) -> list[dict]:
    """One row per case: its swept settings, status and results."""
    out = Path(out)
    meta = read_sweep_file(out)
    axes = list(meta["definition"]["axes"])
    rows = []
    for case in meta["cases"]:
        row = {"case_id": case["id"], **{k: case["settings"].get(k) for k in axes}}
        folder = out / "cases" / case["id"]
        status = case_status(out, case["id"])
        data = (
            _read_json(folder / ("summary.json" if status == "done" else "error.json")) if status != "pending" else {}
        )
        if not isinstance(data, dict):  # damaged since: no result
            status, data = "pending", {}
        row["status"] = status
        row.update(result_values(data))
        row["error"] = data.get("error", "")
        rows.append(row)
    return rows


def write_results(out: Path) -> list[dict]:
    rows = collect(out)
    write_csv_atomic(Path(out) / "results.csv", rows)
    return rows


def check_results_file(folder: Path) -> str:
    """Before a report: results.csv must be a complete table. A damaged one is rebuilt from the
    case folders (the results proper) when the folder is a sweep's; returns a note saying so."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FolderError(f"{folder}: is not a folder. Fix: give a sweep's results folder (its --out)")
    path = folder / "results.csv"
    problem = _csv_problem(path) if path.exists() else None
    if problem is None:
        return ""
    if not (folder / SWEEP_FILE).exists():
        raise FolderError(
            f"{path}: {problem}, and {folder} holds no {SWEEP_FILE} to rebuild it from. "
            "Fix: rerun the sweep's command, which rewrites results.csv"
        )
    read_sweep_file(folder)
    write_results(folder)
    return f"{path} was damaged ({problem}); rebuilt it from the case folders"


def _csv_problem(path: Path) -> str | None:
    import csv

    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return "it is not UTF-8 text"
    try:
        table = list(csv.reader(text.splitlines()))
    except csv.Error as err:
        return f"it does not parse as CSV ({err})"
    if not table or not {"case_id", "status"} <= set(table[0]):
        return "it has no header with case_id and status"
    header = table[0]
    for number, row in enumerate(table[1:], start=2):
        if len(row) != len(header):
            return f"line {number} has {len(row)} fields, the header {len(header)}"
        record = dict(zip(header, row))
        if record["status"] not in ("done", "failed", "pending"):
            return f"line {number} has the status {record['status']!r}"
        for key in NUMBER_KEYS:
            value = record.get(key, "")
            if value not in ("", "None"):
                try:
                    float(value)
                except ValueError:
                    return f"line {number}: {key} {value!r} is not a number"
    return None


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


# --- workers die with the sweep -----------------------------------------------------------
# A sweep killed with kill -9 cannot stop its workers, and orphaned workers would run their cases
# on while the resumed sweep starts the same cases. So each worker asks the kernel for SIGKILL when
# its parent dies (Linux), and watches its parent itself besides (every platform, and the moment
# between spawn and prctl).
PR_SET_PDEATHSIG = 1
PARENT_POLL_S = 0.5


def _worker_init(parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the sweep, which stops the workers
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="efgcut-parent-watch").start()


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent_pid:
            os._exit(1)


# --- Dask ---------------------------------------------------------------------------------


def check_scheduler_address(address: str) -> tuple[str, str, int]:
    """(protocol, host, port) of tcp://HOST:PORT or tls://HOST:PORT (HOST:PORT means tcp)."""

    def fail(problem):
        raise EfgcutError(
            f"--scheduler {address!r}: {problem}. Fix: give the scheduler's address as "
            "tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786 (what `dask scheduler` prints)"
        )

    protocol, sep, rest = address.strip().partition("://")
    if not sep:
        protocol, rest = "tcp", address.strip()
    if protocol in ("http", "https"):
        fail(f"{protocol}:// is the dashboard's address, not the scheduler's")
    if protocol not in ("tcp", "tls"):
        fail(f"the protocol {protocol}:// is not one efgcut connects with")
    host, colon, port = rest.rpartition(":")
    if not colon or not host or "/" in rest:
        fail("it has no port")
    if not port.isdigit() or not 0 < int(port) < 65536:
        fail(f"the port {port!r} is not a number between 1 and 65535")
    return protocol, host.strip("[]"), int(port)


def _probe(host: str, port: int, timeout_s: float) -> str | None:
    """None if a Dask scheduler answers at host:port within timeout_s, else what went wrong. A
    scheduler sends its handshake first, a frame of a few dozen bytes behind its 8-byte length:
    anything else (silence, an HTTP server, garbage) is refused here, within the time, instead of
    hanging the client or letting it read a garbage length as a huge allocation."""
    import socket
    import struct

    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:

            def read(n):
                data = b""
                while len(data) < n:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise TimeoutError
                    sock.settimeout(left)
                    chunk = sock.recv(n - len(data))
                    if not chunk:
                        raise ConnectionError("closed the connection")
                    data += chunk
                return data

            (length,) = struct.unpack("<Q", read(8))
            if not 8 <= length <= 1 << 16:
                return "something listens there but does not speak Dask's protocol"
            read(length)
    except TimeoutError:
        return "something listens there but sends no Dask handshake"
    except (ConnectionError, OSError) as err:
        return f"{type(err).__name__}: {getattr(err, 'strerror', None) or err}"
    return None


def connect(scheduler: str, timeout_s: float = 5.0):
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise EfgcutError("--scheduler needs the 'distributed' package: pip install distributed") from None
    protocol, host, port = check_scheduler_address(scheduler)
    address = f"{protocol}://{host}:{port}"

    def fail(why):
        raise EfgcutError(
            f"cannot reach the Dask scheduler at {address} within {timeout_s:g} s ({why}). "
            "Fix: check the address and that the scheduler is running"
        ) from None

    if protocol == "tcp":
        problem = _probe(host, port, timeout_s)
        if problem:
            fail(problem)
    # the client's own timeout does not bound every stage of its start: bound it from outside
    box: dict = {}

    def start():
        try:
            box["client"] = Client(address, timeout=f"{timeout_s}s")
        except Exception as err:  # reported below, in the calling thread
            box["error"] = err

    thread = threading.Thread(target=start, daemon=True, name="efgcut-dask-connect")
    thread.start()
    thread.join(timeout_s + 1.0)
    if "client" in box:
        return box["client"]
    fail(type(box["error"]).__name__ if "error" in box else "no answer")


def run_sweep(
    out: Path,
    sweep: Sweep,
    jobs: int | None = None,
    scheduler: str | None = None,
    vtk: bool = False,
    retry_failed: bool = False,
    on_progress=None,
) -> list[dict]:
    """Run every pending case; returns the rows of results.csv."""
    out = Path(out)
    sweep.check_size()
    # connected first: an unreachable scheduler is a set-up error and leaves no folder behind
    client = connect(scheduler) if scheduler else None
    try:
        with sweep_lock(out):
            remove_stale_temporaries(out)
            cases = prepare_store(out, sweep)
            return _run(out, cases, client, jobs, vtk, retry_failed, on_progress)
    finally:
        if client is not None:
            client.close()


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
        futures = []
        try:
            futures = [
                client.submit(
                    run_one,
                    c["settings"],
                    folders[c["id"]],
                    vtk,
                    pure=False,
                    key=f"efgcut-{c['id']}",
                    priority=len(todo) - rank,
                )
                for rank, c in enumerate(todo)
            ]
            counts["running"] = min(slots[0], len(futures))
            if on_progress:
                on_progress(dict(counts))
            for fut in dask_completed(futures):
                finished(fut.result())
        except BaseException:
            client.cancel(futures)
            write_results(out)
            raise
        return collect(out)

    import multiprocessing as mp
    from concurrent.futures.process import BrokenProcessPool

    workers = max(1, jobs or os.cpu_count() or 1)
    slots[0] = workers
    # processes are spawned as cases are submitted: the one-thread environment stays until then
    with _single_threaded_children():
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=mp.get_context("spawn"),
            initializer=_worker_init,
            initargs=(os.getpid(),),
        )
        try:
            futures = {pool.submit(run_one, c["settings"], folders[c["id"]], vtk): c["id"] for c in todo}
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    try:
        counts["running"] = min(workers, len(futures))
        if on_progress:
            on_progress(dict(counts))
        for fut in as_completed(futures):
            try:
                record = fut.result()
            except BrokenProcessPool:
                raise EfgcutError(
                    f"a worker process died (killed, or out of memory) while the sweep in {out} ran; "
                    "its finished cases are kept. Fix: repeat the command to resume (with fewer "
                    "--jobs if memory ran out)"
                ) from None
            finished(record)
    except BaseException:
        # Ctrl-C or a dead worker: stop the others now rather than after their current cases
        for process in list(getattr(pool, "_processes", {}).values()):
            process.kill()
        pool.shutdown(wait=True, cancel_futures=True)
        write_results(out)
        raise
    pool.shutdown(wait=True)
    return collect(out)
