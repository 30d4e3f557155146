"""What the commands print, and what a command keeps when it is interrupted."""

from __future__ import annotations

import errno
import os
import sys
from contextlib import contextmanager

from rich.console import Console

# Messages and paths are user text: printed with markup off, so that "[sweep]" or a path with
# brackets is shown as given (rich would take them for style tags).
# soft_wrap: a long message or path stays one line (copyable, greppable) instead of being broken
console = Console(soft_wrap=True)
err_console = Console(stderr=True, soft_wrap=True)

#: What a Ctrl-C leaves of a run or a sweep (the commands that do not say otherwise).
KEPT_BY_DEFAULT = (
    "A run removes its unfinished folder; a sweep keeps its finished cases (repeat the same command to resume)"
)
_kept = {"text": KEPT_BY_DEFAULT}


def say(text: str) -> None:
    console.print(text, markup=False, highlight=False)


def error(text: str) -> None:
    err_console.print("[bold red]efgcut: error:[/] ", end="")
    err_console.print(text, markup=False, highlight=False)


def fmt(v) -> str:
    return f"{v:.2e}" if isinstance(v, float) else str(v)


def on_interrupt(kept: str) -> None:
    """Declare what the running command leaves behind if it is interrupted now (said after
    "interrupted." by `main`)."""
    _kept["text"] = kept


def kept_on_interrupt() -> str:
    return _kept["text"]


def reset_interrupt_note() -> None:
    _kept["text"] = KEPT_BY_DEFAULT


# --- standard streams that a reader may close, or that cannot encode every character ----------

#: Exit status of a command whose standard output was closed before it finished (`efgcut run |
#: head -1`): 128 + SIGPIPE, what a shell reports for a program stopped by a closed pipe.
CLOSED_OUTPUT_STATUS = 141

#: ASCII spellings of the characters efgcut prints, for a stream that cannot encode them
#: (PYTHONIOENCODING=ascii, a C locale): a readable word rather than "?".
ASCII_SPELLINGS = {
    "µ": "u",
    "μ": "u",
    "θ": "theta",
    "γ": "gamma",
    "α": "alpha",
    "°": " deg",
    "×": "x",
    "−": "-",
    "–": "-",
    "—": "-",
    "…": "...",
    "±": "+-",
    "≤": "<=",
    "≥": ">=",
    "→": "->",
    "‘": "'",
    "’": "'",
    "“": '"',
    "”": '"',
}


def encodable(text: str, encoding: str) -> str:
    """text with every character the encoding cannot hold spelled in ASCII (ASCII_SPELLINGS, else
    its letters without accents, else '?')."""
    import unicodedata

    out = []
    for ch in text:
        try:
            ch.encode(encoding)
            out.append(ch)
        except (UnicodeEncodeError, LookupError):
            plain = unicodedata.normalize("NFKD", ch).encode("ascii", "ignore").decode()
            out.append(ASCII_SPELLINGS.get(ch) or plain or "?")
    return "".join(out)


class GuardedStream:
    """A standard stream that never fails a command for being a stream: text it cannot encode is
    spelled in ASCII (`encodable`), and once its reader is gone (EPIPE: `| head` exited) what
    follows is dropped, its file descriptor pointed at /dev/null so that nothing else fails on
    it either, and `reader_gone` set. Any other error (a full disk) is raised as before."""

    def __init__(self, stream):
        self._stream = stream
        self.reader_gone = False

    def _gone(self) -> None:
        self.reader_gone = True
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._stream.fileno())
            os.close(null)
        except (OSError, ValueError, AttributeError):  # not a file descriptor (a test's capture): nothing to point
            pass

    def write(self, text: str) -> int:
        if self.reader_gone:
            return len(text)
        try:
            try:
                return self._stream.write(text)
            except UnicodeEncodeError:
                return self._stream.write(encodable(text, self._stream.encoding or "ascii"))
        except OSError as err:
            if err.errno not in (errno.EPIPE, errno.EBADF):
                raise
            self._gone()
            return len(text)

    def flush(self) -> None:
        if self.reader_gone:
            return
        try:
            self._stream.flush()
        except OSError as err:
            if err.errno not in (errno.EPIPE, errno.EBADF):
                raise
            self._gone()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _open_closed_descriptors() -> None:
    """A standard descriptor closed at the start (`efgcut run >&-`) is opened on /dev/null: else
    the next file efgcut opens would get its number, and anything written to the stream would
    land in that file."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)


@contextmanager
def guarded_streams():
    """sys.stdout and sys.stderr as GuardedStreams while a command runs (restored after); yields
    the stdout one, whose `reader_gone` tells, after the block, whether its reader left early."""
    _open_closed_descriptors()
    saved = sys.stdout, sys.stderr
    out = GuardedStream(sys.stdout if sys.stdout is not None else open(os.devnull, "w"))
    err = GuardedStream(sys.stderr if sys.stderr is not None else open(os.devnull, "w"))
    sys.stdout, sys.stderr = out, err
    try:
        yield out
    finally:
        out.flush()
        err.flush()
        sys.stdout, sys.stderr = saved
