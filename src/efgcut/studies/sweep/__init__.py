"""Running a sweep: a results store that survives kill -9, a process pool or a Dask cluster.

store     sweep.json, the case folders, results.csv, the events log and the lock
local     the process pool on this machine, whose workers die with the sweep
cluster   the connection to a Dask scheduler and the cases run on its workers
run       run_sweep, which ties them: the pending cases, longest first, to the workers
"""

from .cluster import check_scheduler_address, connect
from .run import expected_cost, run_one, run_sweep, still_wanted
from .store import (
    EVENTS_FILE,
    LOCK_FILE,
    SWEEP_FILE,
    ResultsFile,
    case_status,
    check_results_file,
    check_results_table,
    collect,
    prepare_store,
    read_sweep_file,
    rebuild_results,
    sweep_lock,
    write_results,
)

__all__ = [
    "EVENTS_FILE",
    "ResultsFile",
    "LOCK_FILE",
    "SWEEP_FILE",
    "case_status",
    "check_results_file",
    "check_results_table",
    "check_scheduler_address",
    "collect",
    "connect",
    "expected_cost",
    "prepare_store",
    "read_sweep_file",
    "rebuild_results",
    "run_one",
    "run_sweep",
    "still_wanted",
    "sweep_lock",
    "write_results",
]
