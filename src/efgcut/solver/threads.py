"""Thread pools of the two BLAS libraries in one process.

NumPy/SciPy bring OpenBLAS; PARDISO brings MKL. Both spin up a thread per core, and in a cutting run
OpenBLAS only ever sees small dense products and batched 3 x 3 solves, where its threads cost more
than they give and compete with MKL's for the two cores. Measured at 9,356 nodes, theta 0, first
5 um: 26.2 s with both pools at two threads, 14.9 s with OpenBLAS at one (MKL keeps two);
default case: set-up 2.2 -> 1.9 s, solves 0.34 -> 0.20 s.
"""

from __future__ import annotations

import functools
from contextlib import contextmanager

from threadpoolctl import ThreadpoolController


@contextmanager
def serial_openblas():
    """OpenBLAS at one thread inside the block (MKL, i.e. PARDISO, unchanged). Selected by
    internal API: threadpool_limits(limits={"openblas": 1}) matches prefixes, and NumPy/SciPy's
    OpenBLAS is 'libscipy_openblas'."""
    with ThreadpoolController().select(internal_api="openblas").limit(limits=1):
        yield


def with_serial_openblas(func):
    """Decorator form of serial_openblas."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with serial_openblas():
            return func(*args, **kwargs)

    return wrapper
