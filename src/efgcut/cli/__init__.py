"""Command-line interface: `efgcut run`, `sweep`, `report`, `verify`, `bench`, `settings`.

Every expected failure (bad input, an unusable folder, a singular moment matrix, a solver failure)
is an EfgcutError: the CLI prints its message and exits with status 2, without a traceback; an
interrupt (Ctrl-C) exits with 130 after saying what the command kept. The options of the case
settings and their help come from the CuttingCase fields (one source: description, unit, range,
default).

`app.py` holds the typer app and `main` (the error and interrupt handling); `options.py` the case
options and the checks of paths and options; one module per command or group of commands.
"""

from .app import app, main

__all__ = ["app", "main"]
