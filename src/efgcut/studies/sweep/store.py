"""The results store of a sweep (its --out folder), which survives kill -9:

    sweep.json          the sweep's definition and its cases (written once, atomically)
    cases/<id>/         one run's files; summary.json (written last) marks a finished case,
                        error.json a failed one
    results.csv         one row per case: rebuilt when a sweep starts, a row appended per finished
                        case, written whole when it ends (`ResultsFile`)
    events.log          one line per case started, done, failed or cancelled (its sweep gone),
                        with the worker's PID
    .lock               held (flock) by the running sweep; names its PID (and each case folder's
                        .lock is held by the worker that runs the case: `runner.claimed_folder`)
A case without summary.json or error.json is pending, so a rerun of the same command resumes;
a folder holding a different sweep, or in use by a live sweep, is refused.
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

from ..._version import __version__
from ...cutting.results import CSV_COLUMNS, NUMBER_COLUMNS, csv_values, summary_problem
from ...errors import EfgcutError, FolderError
from ...io.atomic import is_temporary, naming, write_csv_atomic, write_json_atomic, write_text_atomic
from ...io.folder import LOCK_FILE, exclusive_lock
from ...runner import SWEEP_FILE
from ..grid import Sweep, case_id

EVENTS_FILE = "events.log"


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
            f"{path}: is not an efgcut sweep file ({what}). Fix: restore {SWEEP_FILE} from a copy, or run "
            "the sweep into a new --out folder"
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
    problem = _definition_problem(definition)
    if problem:
        fail(problem)
    cases = meta.get("cases")
    if not isinstance(cases, list) or not all(
        isinstance(c, dict) and isinstance(c.get("id"), str) and isinstance(c.get("settings"), dict) for c in cases
    ):
        fail("no 'cases' list of {'id', 'settings'}")
    if any(not c["id"] or "/" in c["id"] or c["id"].startswith(".") for c in cases):
        fail("a case id is not a folder name")


def _why(err: Exception) -> str:
    if isinstance(err, UnicodeDecodeError):
        return f"not UTF-8 text at byte {err.start}"
    if isinstance(err, json.JSONDecodeError):
        return f"not complete JSON: {err.msg} at line {err.lineno}, column {err.colno}"
    return getattr(err, "strerror", None) or str(err)


def _definition_problem(definition: dict) -> str | None:
    """What in a definition's base and axes no sweep could have written: a key that is no
    setting, an axis that is no non-empty list, a number setting whose value is no number."""
    from ...cutting.config import CuttingCase

    fields = CuttingCase.model_fields
    values = [(k, v) for k, v in definition.get("base", {}).items()]
    for key, axis in definition["axes"].items():
        if not isinstance(axis, list) or not axis:
            return f"the axis {key!r} is not a non-empty list"
        values += [(key, v) for v in axis]
    for key, value in values:
        if key not in fields:
            return f"{key!r} is not a setting"
        if fields[key].annotation in (float, int, float | None, int | None) and value is not None:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f"{key} = {value!r} is not a number"
    return None


def read_sweep_file(out: Path) -> dict:
    path = Path(out) / SWEEP_FILE
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FolderError(
            f"{path}: is unreadable ({_why(err)}). Fix: restore {SWEEP_FILE} from a copy, or run the sweep "
            "into a new --out folder"
        ) from None
    _check_shape(meta, path)
    return meta


def _check_cases(path: Path, found: list, wanted: list) -> None:
    if _normalise(found) != _normalise(wanted):
        raise FolderError(
            f"{path}: its list of cases is not the one its definition gives (edited by hand, or a "
            "duplicated or missing case, or written by another efgcut version), so its results cannot be "
            f"trusted to be that sweep's. Fix: restore {SWEEP_FILE} from a copy, or run the sweep into a new "
            "--out folder"
        )


def check_cases_follow(out: Path, meta: dict) -> None:
    """A read sweep.json's cases are the ones its definition gives, as a resume requires: a case
    edited, duplicated or removed by hand would put results under settings they are not of."""
    path = Path(out) / SWEEP_FILE
    definition = meta["definition"]
    try:
        sweep = Sweep(base=definition.get("base", {}), axes=definition["axes"])
        wanted = [{"id": case_id(s), "settings": s} for s in sweep.cases()]
    except EfgcutError as err:
        raise FolderError(
            f"{path}: its definition does not give a sweep ({err}). Fix: restore {SWEEP_FILE} from a copy, or "
            "run the sweep into a new --out folder"
        ) from None
    _check_cases(path, meta["cases"], wanted)


def prepare_store(out: Path, sweep: Sweep, on_note=None) -> list[dict]:
    """Create or check the store (the caller holds its lock); returns [{'id', 'settings'}] for every
    case. on_note(text) hears of damaged case results discarded (their cases run again)."""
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
        _check_cases(path, old["cases"], cases)
        _discard_damaged_results(out, old["cases"], on_note)
        return old["cases"]
    foreign = [p.name for p in out.iterdir() if p.name != LOCK_FILE and not is_temporary(p)]
    if foreign:
        raise FolderError(
            f"--out {out} is not empty and holds no sweep ({', '.join(sorted(foreign)[:5])}). "
            "Fix: use a new or empty folder"
        )
    with naming(path):
        write_json_atomic(path, {"efgcut_version": __version__, "definition": definition, "cases": cases})
    return cases


#: A case's records: summary.json marks it done, error.json failed.
RECORDS = (("summary.json", "done"), ("error.json", "failed"))


def _record_problem(name: str, data) -> str | None:
    if data is None:
        return "it does not read as JSON text"
    if name == "summary.json":
        return summary_problem(data)
    if not isinstance(data, dict) or not isinstance(data.get("error"), str):
        return "it is not a record with an 'error' message"
    return None


def case_record(folder: Path) -> tuple[str, dict, str]:
    """(status, record, note) of a case folder, each record read once: 'done' with its
    summary.json, 'failed' with its error.json, or 'pending' with {}; note says which record is
    damaged (torn, not JSON, or not of the shape efgcut writes: no result, so the case is pending)."""
    for name, status in RECORDS:
        path = Path(folder) / name
        if path.exists():
            data = _read_json(path)
            problem = _record_problem(name, data)
            if problem is None:
                return status, data, ""
            return "pending", {}, f"{name} is damaged ({problem}): rerun the sweep's command to run the case again"
    return "pending", {}, ""


def _discard_damaged_results(out: Path, cases: list[dict], on_note=None) -> None:
    """A summary.json or error.json that is damaged (torn or edited after the fact: they are
    written atomically) is no result: removed, so that its case runs again, and said so."""
    for c in cases:
        folder = Path(out) / "cases" / c["id"]
        for name, _ in RECORDS:
            path = folder / name
            problem = _record_problem(name, _read_json(path)) if path.exists() else None
            if problem:
                path.unlink()
                event(out, f"discarded {c['id']}/{name}: {problem}")
                if on_note:
                    on_note(f"note: case {c['id']}: its {name} was damaged ({problem}); the case runs again")


@contextmanager
def sweep_lock(out: Path):
    """Hold the sweep folder for this process. flock is released by the OS when the holder dies,
    so a killed sweep never blocks its resume; a second live sweep is refused by name and PID."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FolderError(f"--out {out}: is a file, not a folder. Fix: name a new folder")
    new_lock = not (out / LOCK_FILE).exists()
    created = False

    class Busy(FolderError):
        pass

    def busy(holder: str) -> FolderError:
        return Busy(
            f"--out {out} is in use by a running sweep ({holder}). Fix: wait for it to finish, "
            "or stop it (its finished cases are kept) and repeat the command"
        )

    try:
        # the folder is created inside the clean-up below: a signal between its creation and the
        # sweep's definition (SIGTERM early in a sweep) leaves no folder holding only a lock
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.mkdir()
            created = True
        except FileExistsError:
            pass
        except OSError as err:
            raise FolderError(
                f"--out {out}: cannot be created or written ({err.strerror}). Fix: name a folder you can write to"
            ) from None
        with exclusive_lock(out, busy):
            yield
    except Busy as err:
        # another sweep holds the folder: nothing of it is touched
        raise FolderError(str(err)) from None
    except BaseException:
        # a sweep that stopped before writing its definition leaves nothing behind: not its
        # folder, nor its lock file in a folder that was refused
        if not (out / SWEEP_FILE).exists():
            if created:
                shutil.rmtree(out, ignore_errors=True)
            elif new_lock:
                (out / LOCK_FILE).unlink(missing_ok=True)
        raise


def event(out: Path, text: str) -> None:
    """One line of the sweep's events log: who started and finished which case (a single small
    O_APPEND write, so lines of concurrent workers never interleave)."""
    line = f"{time.strftime('%Y-%m-%d %H:%M:%S')} pid {os.getpid()} {text}\n".encode()
    path = Path(out) / EVENTS_FILE
    with naming(path):
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, line)
        finally:
            os.close(fd)


def case_status(out: Path, cid: str) -> str:
    """done, failed or pending (`case_record`): a damaged record is no result."""
    return case_record(Path(out) / "cases" / cid)[0]


def collect(out: Path) -> list[dict]:
    """One row per case: its swept settings, status and results (the error of a failed case, or
    what is damaged of a pending one)."""
    out = Path(out)
    meta = read_sweep_file(out)
    axes = list(meta["definition"]["axes"])
    rows = []
    started = _case_folders(out)  # a case never started has no folder: nothing to look for in it
    for case in meta["cases"]:
        if case["id"] in started:
            status, data, note = case_record(out / "cases" / case["id"])
        else:
            status, data, note = "pending", {}, ""
        error = data.get("error", "") if status == "failed" else note
        rows.append(case_row(case, axes, status, csv_values(data) if data else dict(_NO_VALUES), error))
    return rows


_NO_VALUES = csv_values({})


def _case_folders(out: Path) -> set[str]:
    try:
        return set(os.listdir(Path(out) / "cases"))
    except FileNotFoundError:
        return set()


def case_row(case: dict, axes: list[str], status: str, values: dict, error: str) -> dict:
    """results.csv's row of a case ({'id', 'settings'}): its swept settings, its status, its
    results (values: `csv_values` of its summary.json, or of error.json if it failed) and error."""
    row = {"case_id": case["id"], **{k: case["settings"].get(k) for k in axes}}
    row["status"] = status
    row.update(values)
    row["error"] = error
    return row


def write_results(out: Path) -> list[dict]:
    rows = collect(out)
    write_csv_atomic(Path(out) / "results.csv", rows)
    return rows


def check_results_file(folder: Path) -> str:
    """Before a report: results.csv must be a complete table of sound case records. A damaged or
    missing one, or one beside a damaged case record, is rebuilt from the case folders (the
    results proper) when the folder is a sweep's; returns the notes saying so ('' if none)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FolderError(f"{folder}: is not a folder. Fix: give a sweep's results folder (its --out)")
    path = folder / "results.csv"
    missing = not path.exists()
    problem = "it is missing" if missing else check_results_table(path)
    if not (folder / SWEEP_FILE).exists():
        if not missing and problem is not None:
            raise FolderError(
                f"{path}: {problem}, and {folder} holds no {SWEEP_FILE} to rebuild it from. "
                "Fix: rerun the sweep's command, which rewrites results.csv"
            )
        return ""
    meta = read_sweep_file(folder)
    check_cases_follow(folder, meta)
    damaged = [(c["id"], note) for c in meta["cases"] if (note := case_record(folder / "cases" / c["id"])[2])]
    if problem is None and not damaged:
        return ""
    write_results(folder)
    said = "was missing" if missing else f"was damaged ({problem})"
    notes = [f"{path} {said}; rebuilt it from the case folders"] if problem else []
    notes += [f"note: case {cid}: {note}; it is not counted as done" for cid, note in damaged]
    return "\n".join(notes)


def check_results_table(path: Path, every_column: bool = True) -> str | None:
    """What makes results.csv no complete table (None if it is one): not UTF-8, not CSV, rows of
    another length than the header, a status or a number that is none; with every_column, a
    result column missing (a table of an older version lacks the newer ones: readable, but a
    report rebuilds it)."""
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
    missing = [k for k in CSV_COLUMNS if k not in header] if every_column else []
    if missing:
        return f"it lacks the column(s) {', '.join(missing)}"
    for number, row in enumerate(table[1:], start=2):
        if len(row) != len(header):
            return f"line {number} has {len(row)} fields, the header {len(header)}"
        record = dict(zip(header, row))
        if record["status"] not in ("done", "failed", "pending"):
            return f"line {number} has the status {record['status']!r}"
        for key in (k for k in NUMBER_COLUMNS if k in record):
            value = record[key]
            if value not in ("", "None"):
                try:
                    float(value)
                except ValueError:
                    return f"line {number}: {key} {value!r} is not a number"
    return None


class ResultsFile:
    """results.csv while a sweep runs, in time linear in its cases (a rebuild from every case's
    summary after each finished case made it quadratic: 0.28 s per rebuild at 3,000 cases):

    - rebuilt from the case folders (`collect`) when the sweep starts or resumes, listing the
      cases finished so far;
    - one row appended as each case finishes: one O_APPEND write of a whole line, which a full
      disk that cuts it short takes back, so a reader or a kill -9 finds whole rows only;
    - written whole when the sweep ends (atomically, in sweep.json's order, every case not
      finished as pending): the table a rebuild from the case folders gives.

    `efgcut report` rebuilds it first (`rebuild_results`), a resume on start, a stopped sweep as
    it stops. seconds is the time spent on it (what `efgcut bench --results-store` measures)."""

    def __init__(self, out: Path):
        t = time.perf_counter()
        self.path = Path(out) / "results.csv"
        meta = read_sweep_file(out)
        self.axes = list(meta["definition"]["axes"])
        self.cases = {c["id"]: c for c in meta["cases"]}
        self.rows = collect(out)
        self.index = {row["case_id"]: i for i, row in enumerate(self.rows)}
        self.header = ["case_id", *self.axes, "status", *CSV_COLUMNS, "error"]
        finished = [row for row in self.rows if row["status"] != "pending"]
        write_text_atomic(self.path, _csv_lines(self.header, finished, header=True))
        with naming(self.path):
            self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        self.seconds = time.perf_counter() - t

    def add(self, cid: str, status: str, record: dict) -> dict:
        """The finished case cid's row appended; record: its results.csv values (as `csv_values`
        gives them: `run.run_one` sends them) and its error if it failed."""
        t = time.perf_counter()
        values = {k: record.get(k) for k in CSV_COLUMNS}
        row = case_row(self.cases[cid], self.axes, status, values, record.get("error", ""))
        self.rows[self.index[cid]] = row
        with naming(self.path):
            _append(self._fd, _csv_lines(self.header, [row], header=False).encode())
        self.seconds += time.perf_counter() - t
        return row

    def write_whole(self) -> None:
        """The whole table, as `write_results` writes it, from the rows held here."""
        t = time.perf_counter()
        self.close()
        text = _csv_lines(self.header, self.rows, header=True) if self.rows else ""
        write_text_atomic(self.path, text)
        self.seconds += time.perf_counter() - t

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _csv_lines(columns: list[str], rows: list[dict], header: bool) -> str:
    """rows as CSV lines of the columns, as `write_csv_atomic` writes them (header: with the
    header line). The values are scalars (`csv_values`), made finite as it makes them."""
    import csv
    import io

    buf = io.StringIO()
    writer = csv.writer(buf)
    if header:
        writer.writerow(columns)
    writer.writerows([_finite(row.get(k)) for k in columns] for row in rows)
    return buf.getvalue()


def _finite(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _append(fd: int, data: bytes) -> None:
    """data at the end of the file open as fd (O_APPEND) in one write; a write cut short (a full
    disk) is taken back, so that the file never ends in a torn row."""
    size = os.fstat(fd).st_size
    written = os.write(fd, data)
    if written != len(data):
        os.ftruncate(fd, size)
        raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} (a row was cut short and taken back)")


def rebuild_results(folder: Path) -> bool:
    """results.csv rebuilt from the case folders (before a report), unless a sweep runs there
    now: it appends to the file as its cases finish. Returns whether it was rebuilt."""
    folder = Path(folder)
    if not (folder / SWEEP_FILE).is_file():
        return False

    class Running(Exception):
        pass

    try:
        with exclusive_lock(folder, Running):
            write_results(folder)
    except Running:
        return False
    return True
