"""Studies: sweeps over settings (local pool or Dask), the results store, reports."""

from .grid import STUDIES, Sweep, build_sweep, case_id
from .report import build_report
from .sweep import collect, run_sweep

__all__ = ["STUDIES", "Sweep", "build_report", "build_sweep", "case_id", "collect", "run_sweep"]
