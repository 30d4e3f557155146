import os
import sys
import time
from pathlib import Path

# Keep BLAS from oversubscribing the 2-core CI machine when tests spawn processes.
os.environ.setdefault("OMP_NUM_THREADS", "2")


def pytest_addoption(parser):
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite tests/golden/forces.json from the current code (a deliberate force change)",
    )


def cli(capsys, *args):
    """`efgcut ARGS` in this process (fast); returns (exit status, stdout, stderr). An exception
    that escapes main() (what a user would see as a traceback) fails the test by itself."""
    from efgcut import cli as efgcut_cli

    saved = sys.argv
    sys.argv = ["efgcut", *args]
    try:
        efgcut_cli.main()
        code = 0
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
    finally:
        sys.argv = saved
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def alive(pid: int) -> bool:
    """Whether process pid runs (a zombie has ended)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def events(out: Path) -> list[tuple[str, str]]:
    """(what, case id) of each line of a sweep's events log."""
    from efgcut.studies.sweep import EVENTS_FILE

    path = out / EVENTS_FILE
    lines = path.read_text().splitlines() if path.exists() else []
    return [tuple(line.split()[-2:]) for line in lines]


def wait_for(condition, timeout: float, step: float = 0.05) -> bool:
    """Poll condition() until it holds or timeout seconds pass; its last answer."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if condition():
            return True
        time.sleep(step)
    return condition()
