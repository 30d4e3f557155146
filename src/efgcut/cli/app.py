"""The typer app with every command, and `main`: expected failures and interrupts as messages
with an exit status, never a traceback."""

from __future__ import annotations

import signal
import sys

import typer

from ..errors import EfgcutError, Interrupted
from .calibrate import calibrate
from .output import error, kept_on_interrupt, reset_interrupt_note
from .run import run
from .settings import settings, version
from .sweep import report, sweep
from .verify import bench, verify

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="efgcut: Element-Free Galerkin simulation of orthogonal cutting of fibre composites.",
)
# in this order in `efgcut --help`
for command in (verify, bench, run, sweep, report, calibrate, settings, version):
    app.command()(command)


def _interrupt(signum, frame):
    raise Interrupted()


def main() -> None:
    previous = signal.signal(signal.SIGINT, _interrupt)
    reset_interrupt_note()
    try:
        app()
    except EfgcutError as err:
        error(str(err))
        sys.exit(2)
    except (Interrupted, KeyboardInterrupt):
        error(f"interrupted. {kept_on_interrupt()}")
        sys.exit(130)
    except MemoryError:
        error(
            "out of memory. Fix: use fewer nodes or a lower quadrature_order, or lower max_memory_mb so that "
            "such a case is refused before it starts"
        )
        sys.exit(2)
    except OSError as err:
        # a disk or permission problem met while writing results: name the path, not a traceback
        where = f" {err.filename}" if err.filename else ""
        error(f"cannot use{where}: {err.strerror or err}. Fix: check the path, its permissions and the free disk space")
        sys.exit(2)
    finally:
        signal.signal(signal.SIGINT, previous)
