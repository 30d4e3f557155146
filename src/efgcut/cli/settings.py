"""`efgcut settings` (the reference of every setting), `efgcut materials` (the named materials
with their constants and sources) and `efgcut version`."""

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
    config: Path | None = typer.Option(
        None, "--config", help="Show the derived values of the case in this TOML file (as `efgcut run` reads it)."
    ),
    set_: list[str] | None = typer.Option(
        None, "--set", help="A setting as KEY=VALUE for the derived values shown (repeatable)."
    ),
) -> None:
    """Every setting of a case: name, unit, default, allowed range and meaning; then the values
    the unset settings of a case (the default one, or --config / --set) resolve to, and why."""
    from ..cutting.config import make_case
    from ..settings_doc import derived_rows, rows
    from ..settings_doc import markdown as render
    from .run import run_settings

    given = bool(config or set_)
    case = make_case(**run_settings(config, set_ or [], {})[0])  # a bad setting is refused before any output
    if _reference_written(write, markdown, render):
        return
    t = Table(title="efgcut settings (TOML keys; --set KEY=VALUE)")
    for col in ("setting", "option", "unit", "default", "allowed", "meaning"):
        t.add_column(col)
    for row in rows():
        t.add_row(*(escape(str(x).replace("`", "")) for x in row))
    console.print(t)
    d = Table(title=f"derived values of {'this' if given else 'the default'} case (summary.json 'derived')")
    for col in ("value", "resolved to", "unit", "rule"):
        d.add_column(col)
    for row in derived_rows(case):
        d.add_row(*(escape(str(x).replace("`", "")) for x in row))
    console.print(d)


def _reference_written(write: Path | None, markdown: bool, render) -> bool:
    """--write FILE or --markdown of a generated reference (render() its Markdown): whether one
    was asked for and done."""
    if write is not None:
        writable_file(write, "--write")
        from ..io.atomic import write_text_atomic

        write_text_atomic(write, render())
        say(f"wrote {write}")
        return True
    if markdown:
        sys.stdout.write(render())
        return True
    return False


def materials(
    markdown: bool = typer.Option(False, "--markdown", help="Print the reference as Markdown (docs/materials.md)."),
    write: Path | None = typer.Option(None, "--write", help="Write the Markdown reference to this file."),
) -> None:
    """The named materials (`--set material=NAME`): lamina constants (MPa), whether the
    cutting-plane strengths are measured or derived, and the sources (docs/materials.md has each
    value's source and the fracture energies)."""
    from ..material.library import REQUIRED
    from ..materials_doc import listing
    from ..materials_doc import markdown as render

    if _reference_written(write, markdown, render):
        return
    for key, name, *values, table, source in listing():
        constants = "  ".join(f"{k} {v}" for k, v in zip(REQUIRED, values))
        say(f"{key} ({name}): {constants} (MPa); cutting-plane strengths {table}")
        say(f"    source: {source}")
    say("Use one with --set material=NAME; docs/materials.md has the source of each value.")


def version() -> None:
    """Print the efgcut version."""
    say(__version__)
