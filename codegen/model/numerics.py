"""Numerical warnings of a computation whose result is checked: off."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator

import numpy as np

__all__ = ["checked_numerics"]


@contextlib.contextmanager
def checked_numerics() -> Iterator[None]:
    """numpy's floating-point warnings and every RuntimeWarning (scipy's too) off, for a
    computation whose caller checks the result (finite, solved to its tolerance) and
    refuses it with one line: extreme inputs overflow on the way, and the warnings would
    only be noise before that line."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        yield
