"""The results store of a sweep (its --out folder), which survives kill -9:

    sweep.json          the sweep's definition and its cases (written once, atomically)
    cases/<id>/         one run's files; summary.json (written last) marks a finished case,
                        error.json a failed one
    results.csv         one row per case, rebuilt atomically after every finished case
    events.log          one line per case started, done or failed, with the worker's PID
    .lock               held (flock) by the running sweep; names its PID
A case without summary.json or error.json is pending, so a rerun of the same command resumes;
a folder holding a different sweep, or in use by a live sweep, is refused.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

from ..._version import __version__
from ...cutting.results import CSV_COLUMNS, NUMBER_COLUMNS, csv_values, summary_problem
from ...errors import FolderError
from ...io.atomic import is_temporary, write_csv_atomic, write_json_atomic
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
        if _normalise(old["cases"]) != _normalise(cases):
            raise FolderError(
                f"{path}: its list of cases is not the one its definition gives (edited by hand, or a "
                "duplicated or missing case), so its results cannot be trusted to be that sweep's. Fix: "
                f"restore {SWEEP_FILE} from a copy, or run the sweep into a new --out folder"
            )
        _discard_damaged_results(out, old["cases"], on_note)
        return old["cases"]
    foreign = [p.name for p in out.iterdir() if p.name != LOCK_FILE and not is_temporary(p)]
    if foreign:
        raise FolderError(
            f"--out {out} is not empty and holds no sweep ({', '.join(sorted(foreign)[:5])}). "
            "Fix: use a new or empty folder"
        )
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
    created = not out.exists()
    new_lock = not (out / LOCK_FILE).exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise FolderError(
            f"--out {out}: cannot be created or written ({err.strerror}). Fix: name a folder you can write to"
        ) from None

    def busy(holder: str) -> FolderError:
        return FolderError(
            f"--out {out} is in use by a running sweep ({holder}). Fix: wait for it to finish, "
            "or stop it (its finished cases are kept) and repeat the command"
        )

    with exclusive_lock(out, busy):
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


def event(out: Path, text: str) -> None:
    """One line of the sweep's events log: who started and finished which case (a single small
    O_APPEND write, so lines of concurrent workers never interleave)."""
    line = f"{time.strftime('%Y-%m-%d %H:%M:%S')} pid {os.getpid()} {text}\n".encode()
    fd = os.open(Path(out) / EVENTS_FILE, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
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
    for case in meta["cases"]:
        row = {"case_id": case["id"], **{k: case["settings"].get(k) for k in axes}}
        status, data, note = case_record(out / "cases" / case["id"])
        row["status"] = status
        row.update(csv_values(data))
        row["error"] = data.get("error", "") if status == "failed" else note
        rows.append(row)
    return rows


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
