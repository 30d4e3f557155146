"""Atomic file writes: a temporary file in the same folder, then a rename.

A reader (or a resumed run) sees either the old file or the complete new one, never a torn write.
A symbolic link is written through (the file it points to is replaced, the link kept); a FIFO, a
device or a stream such as /dev/stdout is refused (`write_target`): a rename would replace it.
"""

from __future__ import annotations

import csv
import errno
import io
import json
import math
import os
import secrets
import stat
from contextlib import contextmanager
from pathlib import Path

from ..errors import FolderError

_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISDIR, "a folder"),
)


def write_target(path: Path, what: str = "") -> Path:
    """The file an atomic write of path replaces: path itself, or for a symbolic link the file the
    link points to (written through: the link stays a link, and a link to a file not there yet
    creates that file). Refused with a FolderError naming the path (what: the option that named
    it): anything but a regular file (a FIFO, a device, a socket, a folder), which a rename would
    replace with a regular file, a process's streams (`/dev/stdout`, `/dev/fd/N`, `/proc/...`,
    also behind a link: not files), and a link that loops."""
    path = Path(path)
    named = f"{what} {path}" if what else str(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        mode = None  # a new file, or a link to one
    except OSError as err:
        problem = "is a symbolic link that loops" if err.errno == errno.ELOOP else f"cannot be used ({err.strerror})"
        raise FolderError(f"{named}: {problem}. Fix: name a regular file") from None
    for is_kind, kind in _KINDS:
        if mode is not None and is_kind(mode):
            raise FolderError(
                f"{named}: is {kind}, not a regular file; efgcut writes a file whole and then renames it into "
                "place, which would replace it. Fix: name a regular file"
            )
    real = Path(os.path.realpath(path))
    if any(_is_stream_path(hop) for hop in (*_link_hops(path), str(real))):
        raise FolderError(
            f"{named}: is a stream (/dev/stdout, /dev/fd/..., /proc/...), not a file. Fix: name a regular file, "
            "and read it from there"
        )
    if real != path.absolute() and not real.parent.is_dir():
        raise FolderError(
            f"{named}: is a symbolic link to {real}, whose folder does not exist. Fix: create it or name another file"
        )
    return real if real != path.absolute() else path


#: Paths that name a process's streams rather than files: through them, a rename would replace
#: whatever the stream is (a terminal, a pipe, a file the shell opened), so they are refused.
#: The rest of /dev is refused by its kind (a device), so that a tmpfs such as /dev/shm stays usable.
_STREAM_ROOTS = ("/proc", "/dev/fd", "/dev/stdin", "/dev/stdout", "/dev/stderr")


def _is_stream_path(text: str) -> bool:
    return any(text == root or text.startswith(root + "/") for root in _STREAM_ROOTS)


def _link_hops(path: Path, limit: int = 40) -> list[str]:
    """path and each path its symbolic links lead to, in order (absolute, not resolved further)."""
    hops = [os.path.abspath(path)]
    while os.path.islink(hops[-1]) and len(hops) < limit:
        hops.append(os.path.normpath(os.path.join(os.path.dirname(hops[-1]), os.readlink(hops[-1]))))
    return hops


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


def _new_temporary(path: Path) -> tuple[int, str]:
    """A new file beside path, open for writing, with the permissions of any file the user creates
    (0666 less the umask, which the kernel applies: reading the umask means setting it, which
    would race with other threads creating files, the ParaView writer's)."""
    while True:
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), str(tmp)
        except FileExistsError:
            continue


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write data to path whole or not at all (`write_target` says which file that replaces)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path = write_target(path)
    fd, tmp = _new_temporary(path)
    try:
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
