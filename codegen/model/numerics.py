"""Numerical warnings of a computation whose result is checked: off; BLAS on one thread
where the matrices are tiny."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from threadpoolctl import threadpool_limits

__all__ = ["checked_numerics", "single_threaded_blas"]


@contextlib.contextmanager
def checked_numerics() -> Iterator[None]:
    """numpy's floating-point warnings and every RuntimeWarning (scipy's too) off, for a
    computation whose caller checks the result (finite, solved to its tolerance) and
    refuses it with one line: extreme inputs overflow on the way, and the warnings would
    only be noise before that line."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def single_threaded_blas() -> threadpool_limits:
    """Context limiting BLAS to one thread, for computations on tiny matrices (tuning's
    populations, nx <= 15; identify's fits, a 40-DOF beam and 6 modes).

    A multi-threaded OpenBLAS only hands such matrices between threads, and on a loaded
    2-core machine those hand-offs stall: the full default tune measured 7.8 s median (30 s
    worst) with threads, 0.85 s without; identify of the 5 s plan run 27 s of CPU with
    threads, 8 s without (same values, bit for bit).
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")
