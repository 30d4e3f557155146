"""What the commands print, and what a command keeps when it is interrupted."""

from __future__ import annotations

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
