"""`efgcut settings` (the reference of every setting) and `efgcut version`."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from .._version import __version__
from .options import writable_file
from .output import console, say


def settings(
    markdown: bool = typer.Option(False, "--markdown", help="Print the reference as Markdown (docs/settings.md)."),
    write: Path | None = typer.Option(None, "--write", help="Write the Markdown reference to this file."),
) -> None:
    """Every setting of a case: name, unit, default, allowed range and meaning."""
    from ..settings_doc import markdown as render
    from ..settings_doc import rows

    if write is not None:
        writable_file(write, "--write")
        from ..io.atomic import write_text_atomic

        write_text_atomic(write, render())
        say(f"wrote {write}")
        return
    if markdown:
        sys.stdout.write(render())
        return
    t = Table(title="efgcut settings (TOML keys; --set KEY=VALUE)")
    for col in ("setting", "option", "unit", "default", "allowed", "meaning"):
        t.add_column(col)
    for row in rows():
        t.add_row(*(escape(str(x).replace("`", "")) for x in row))
    console.print(t)


def version() -> None:
    """Print the efgcut version."""
    say(__version__)
