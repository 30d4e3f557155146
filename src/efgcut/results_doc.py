"""The results reference (docs/results.md), generated from the schema of a run's results so that
it cannot drift from the code: `python -m efgcut.results_doc > docs/results.md`."""

import sys

from .cutting.results import markdown

if __name__ == "__main__":
    sys.stdout.write(markdown())
