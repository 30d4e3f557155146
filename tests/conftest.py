import os
import sys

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
