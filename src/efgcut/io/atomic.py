"""Atomic file writes: a temporary file in the same folder, then a rename.

A reader (or a resumed run) sees either the old file or the complete new one, never a torn write.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def naming(path: Path):
    """An OSError in the block carries path as its filename if it names none: a write() that
    fails on a full disk says only "No space left on device", and the user needs the file."""
    try:
        yield
    except OSError as err:
        if err.filename is not None or err.errno is None:
            raise
        raise OSError(err.errno, err.strerror or str(err), str(path)) from err


def write_bytes_atomic(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    write_bytes_atomic(path, text.encode())


def write_json_atomic(path: Path, data) -> None:
    """Standard JSON: a NaN or inf (a force never measured, a quantity undefined) is written as
    null, since other tools reject the NaN that Python's json would write."""
    write_text_atomic(path, json.dumps(finite_or_none(data), indent=2, default=_jsonable, allow_nan=False) + "\n")


def write_csv_atomic(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(finite_or_none(rows))
    write_text_atomic(path, buf.getvalue())


def finite_or_none(value):
    """value with every non-finite float (also in nested dicts, lists and numpy arrays) as None."""
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    if type(value).__module__ == "numpy":
        value = _jsonable(value)
        if isinstance(value, list):
            return finite_or_none(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def is_temporary(path: Path) -> bool:
    """Whether path is the temporary of an atomic write (`.NAME.*.tmp`), finished or torn."""
    name = Path(path).name
    return name.startswith(".") and name.endswith(".tmp")


def remove_stale_temporaries(folder: Path) -> None:
    """Delete the temporaries of writes that a killed process left (a finished write renames its
    temporary, so any still there is garbage)."""
    for tmp in Path(folder).glob(".*.tmp"):
        tmp.unlink(missing_ok=True)


def _jsonable(value):
    try:
        import numpy as np

        if isinstance(value, np.generic):
            return value.item()
        if isinstance(value, np.ndarray):
            return value.tolist()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
