"""A results folder that one process owns while it writes, and the files it may delete there.

Two rules keep runs from mixing or destroying what is not theirs:
- a lock: a writer holds `flock` on the folder's `.lock` for as long as it writes (the OS releases it
  when the holder dies, kill -9 included, so a killed run never blocks the next); a second writer is
  refused with the holder's PID and start time;
- a record: before a writer creates a file or folder it adds the name to the folder's
  `.efgcut-files`. efgcut deletes only names recorded there (an unfinished run's files when the
  folder is reused, or what an interrupted run wrote), never a file a user put beside them, and a
  folder holding names it did not record is refused.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import FolderError
from .atomic import is_temporary, naming, remove_stale_temporaries, write_text_atomic

LOCK_FILE = ".lock"
RECORD_FILE = ".efgcut-files"
#: The files of efgcut's own bookkeeping in a folder: never a result, never a user's.
BOOKKEEPING = (LOCK_FILE, RECORD_FILE)


def check_folder_path(folder: Path, option: str = "--out") -> None:
    """Refuse, by name, a results folder's path that cannot become a folder: a symbolic link that
    loops or points to nothing (itself or a folder above it), or a path through a file. A link
    to a folder is used as that folder."""
    folder = Path(folder)
    named = f"{option} {folder}" if option else str(folder)
    try:
        os.stat(folder)
        return
    except FileNotFoundError:
        pass
    except OSError as err:
        problem = {
            errno.ELOOP: "is, or passes through, a symbolic link that loops",
            errno.ENOTDIR: "passes through a file as if it were a folder",
        }.get(err.errno, f"cannot be used ({err.strerror})")
        raise FolderError(f"{named}: {problem}. Fix: name a folder you can create") from None
    for p in (folder, *folder.parents):
        if p.is_symlink() and not p.exists():
            raise FolderError(
                f"{named}: {p} is a symbolic link to {os.readlink(p)}, which does not exist. "
                "Fix: create what it points to, or name another folder"
            )


@contextmanager
def exclusive_lock(folder: Path, busy: Callable[[str], Exception]) -> Iterator[None]:
    """Hold folder/.lock (created if needed; folder must exist) for this process; if another
    process holds it, raise busy(holder), holder being the text that process wrote there."""
    try:
        fd = os.open(Path(folder) / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        raise FolderError(
            f"{folder}: cannot be written ({err.strerror}). Fix: name a folder you can write to"
        ) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise busy(_holder(fd)) from None
        with naming(Path(folder) / LOCK_FILE):  # a full disk names the lock it could not write
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"pid {os.getpid()}, started {time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


def _holder(fd: int, wait_s: float = 1.0) -> str:
    """What the lock's holder wrote in it. A holder that has just taken the lock writes its line
    a moment later: wait for it a little rather than name "another process"."""
    deadline = time.monotonic() + wait_s
    while True:
        text = os.pread(fd, 200, 0).decode(errors="replace").strip()
        if text or time.monotonic() > deadline:
            return text or "another process"
        time.sleep(0.01)


def _read_record(folder: Path) -> tuple[list[str], str | None]:
    """(the names recorded, what is damaged about the record or None)."""
    path = Path(folder) / RECORD_FILE
    if not path.exists() and not path.is_symlink():
        return [], None
    try:
        names = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        return [], f"it does not read as a JSON list ({type(err).__name__})"
    ok = isinstance(names, list) and all(
        isinstance(n, str) and n and "/" not in n and n not in (".", "..") for n in names
    )
    return (names, None) if ok else ([], "it is not a list of file names in the folder")


def recorded(folder: Path) -> list[str]:
    """The names efgcut recorded as its own in folder ([] if none, or if the record is damaged:
    then nothing there counts as efgcut's)."""
    return _read_record(folder)[0]


def record_problem(folder: Path) -> str | None:
    """What is damaged about folder's record of efgcut's files (None if it is sound or absent)."""
    return _read_record(folder)[1]


def foreign_names(folder: Path) -> list[str]:
    """Names in folder that efgcut did not record there (its bookkeeping and temporaries aside)."""
    own = set(recorded(folder))
    return sorted(
        p.name
        for p in Path(folder).iterdir()
        if p.name not in own and p.name not in BOOKKEEPING and not is_temporary(p)
    )


class OwnedFolder:
    """The record of what one writer created in its folder (see the module docstring). Call
    `record(name)` before creating name; `remove_recorded()` deletes what is recorded."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self._names = recorded(self.folder)

    def record(self, name: str) -> Path:
        """Add name (a file or folder directly in the folder) to the record; returns its path."""
        if name not in self._names:
            self._names.append(name)
            write_text_atomic(self.folder / RECORD_FILE, json.dumps(self._names) + "\n")
        return self.folder / name

    def remove_recorded(self) -> None:
        """Delete every recorded file or folder and the temporaries of killed writes; the record
        is emptied."""
        remove_stale_temporaries(self.folder)
        for name in self._names:
            path = self.folder / name
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink(missing_ok=True)
        self._names = []
        (self.folder / RECORD_FILE).unlink(missing_ok=True)
