"""The typer app with every command, and `main`: expected failures and interrupts as messages
with an exit status, never a traceback."""

from __future__ import annotations

import signal
import sys

import typer

from ..errors import EfgcutError, Interrupted
from .calibrate import calibrate
from .output import CLOSED_OUTPUT_STATUS, error, guarded_streams, kept_on_interrupt, reset_interrupt_note
from .run import animate, run
from .settings import materials, settings, version
from .sweep import report, sweep
from .verify import bench, verify

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="efgcut: Element-Free Galerkin simulation of orthogonal cutting of fibre composites.",
)
# in this order in `efgcut --help`
for command in (verify, bench, run, animate, sweep, report, calibrate, settings, materials, version):
    app.command()(command)


#: The signals that stop a command the way Ctrl-C does: a run removes what it wrote, a sweep stops
#: its workers and keeps its finished cases, a benchmark ends its child process. SIGTERM is what
#: `kill`, a batch system and systemd send; SIGHUP what a closed terminal or SSH session sends.
STOP_SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


def _interrupt(signum, frame):
    # once: a second signal during the clean-up must not interrupt the clean-up itself
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def main() -> None:
    """Run the command line: an expected failure is a message and exit status 2, an interrupt
    130 (SIGTERM or SIGHUP: 128 + the signal), a standard output closed before the end
    (`| head -1`) CLOSED_OUTPUT_STATUS once the command has finished its work; never a traceback."""
    previous = {s: signal.signal(s, _interrupt) for s in STOP_SIGNALS}
    reset_interrupt_note()
    try:
        with guarded_streams() as stdout:
            code = _run()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    sys.exit(CLOSED_OUTPUT_STATUS if stdout.reader_gone and code == 0 else code)


def _run() -> int:
    """The command's exit status."""
    try:
        app()
    except SystemExit as stop:
        return stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
    except EfgcutError as err:
        error(str(err))
        return 2
    except KeyboardInterrupt:
        error(f"interrupted. {kept_on_interrupt()}")
        return 130
    except Interrupted as stop:
        how = "interrupted" if stop.signum == signal.SIGINT else f"stopped by {_signal_name(stop.signum)}"
        error(f"{how}. {kept_on_interrupt()}")
        return 128 + stop.signum
    except MemoryError:
        error(
            "out of memory. Fix: use fewer nodes or a lower quadrature_order, or lower max_memory_mb so that "
            "such a case is refused before it starts"
        )
        return 2
    except OSError as err:
        # a disk or permission problem met while writing results: name the path, not a traceback
        where = f" {err.filename}" if err.filename else ""
        error(f"cannot use{where}: {err.strerror or err}. Fix: check the path, its permissions and the free disk space")
        return 2
    return 0
