"""efgcut: Element-Free Galerkin simulation of orthogonal cutting of fibre composites.

The Python interface (see `efgcut.api`)::

    import efgcut
    result = efgcut.simulate(efgcut.CuttingCase(rake_deg=5, fibre_angle_deg=45))
    print(result.cutting_force, result.thrust_force)   # N/mm
    result.save("runs/rake5-theta45")

The command line (`efgcut run`, `sweep`, `report`, `verify`, `bench`) is `efgcut.cli`.
"""

from ._version import __version__
from .api import CuttingCase, CuttingResult, SavedRun, load_run, load_sweep, make_case, simulate
from .errors import EfgcutError, SettingError

__all__ = [
    "CuttingCase",
    "CuttingResult",
    "EfgcutError",
    "SavedRun",
    "SettingError",
    "__version__",
    "load_run",
    "load_sweep",
    "make_case",
    "simulate",
]
