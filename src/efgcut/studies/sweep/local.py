"""A sweep's cases on this machine: a pool of spawned processes, one BLAS thread each, whose
workers die with the sweep.

A sweep killed with kill -9 cannot stop its workers, and orphaned workers would run their cases on
while the resumed sweep starts the same cases. So each worker asks the kernel for SIGKILL when its
parent dies (Linux), and watches its parent itself besides (every platform, and the moment between
spawn and prctl).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

PR_SET_PDEATHSIG = 1
PARENT_POLL_S = 0.5
#: The most local worker processes a sweep starts: more than any machine has cores for, and few
#: enough that the pool's semaphores and the processes' memory stay within what a system allows.
MAX_JOBS = 1024


def check_jobs(jobs: int | None, fix: str = "use e.g. --jobs 2, or leave it out") -> None:
    """A number of local worker processes a sweep can start (None: one per core)."""
    from ...errors import EfgcutError

    if jobs is None:
        return
    if jobs < 1:
        raise EfgcutError(f"option --jobs {jobs}: need at least 1 worker. Fix: {fix}")
    if jobs > MAX_JOBS:
        raise EfgcutError(
            f"option --jobs {jobs}: more worker processes than efgcut starts on one machine (at most "
            f"{MAX_JOBS}; this one has {os.cpu_count() or 1} cores). Fix: {fix}"
        )


class WorkerDied(Exception):
    """A worker process died (killed, or out of memory) while it ran a case."""


@contextmanager
def single_threaded_children():
    """Workers share the cores: one BLAS/MKL thread each (spawned children read these at start)."""
    names = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
    saved = {n: os.environ.get(n) for n in names}
    for n in names:
        os.environ[n] = "1"
    try:
        yield
    finally:
        for n, v in saved.items():
            if v is None:
                os.environ.pop(n, None)
            else:
                os.environ[n] = v


def _worker_init(parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the sweep, which stops the workers
    die_with_parent(parent_pid)


def die_with_parent(parent_pid: int) -> None:
    """In a child process: end it when parent_pid, its parent, dies (kill -9 included)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True, name="efgcut-parent-watch").start()


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(PARENT_POLL_S)
        if os.getppid() != parent_pid:
            os._exit(1)


class _SpawnKeepingProcesses:
    """The spawn context, keeping each worker process the pool starts, so that a stopped sweep
    can kill them at once (the pool itself would wait for their current cases)."""

    def __init__(self):
        self._context = mp.get_context("spawn")
        self.processes: list = []

    def Process(self, *args, **kwargs):  # noqa: N802 - the name the pool calls
        process = self._context.Process(*args, **kwargs)
        self.processes.append(process)
        return process

    def __getattr__(self, name):
        return getattr(self._context, name)


def run_locally(
    work: Callable, tasks: list[tuple], workers: int, on_start: Callable[[int], None], on_done: Callable[[dict], None]
) -> None:
    """work(*args) for each args in tasks on `workers` processes; on_start(n submitted), then
    on_done(record) for each record as it comes. Raises WorkerDied if a worker process died."""
    context = _SpawnKeepingProcesses()
    # processes are spawned as cases are submitted: the one-thread environment stays until then
    with single_threaded_children():
        pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=_worker_init, initargs=(os.getpid(),)
        )
        try:
            futures = [pool.submit(work, *args) for args in tasks]
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    try:
        on_start(len(futures))
        for fut in as_completed(futures):
            try:
                record = fut.result()
            except BrokenProcessPool:
                raise WorkerDied from None
            on_done(record)
    except BaseException:
        # Ctrl-C or a dead worker: stop the others now rather than after their current cases
        for process in context.processes:
            if process.is_alive():
                process.kill()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
