"""Timing-sensitive test blocks without the cyclic garbage collector's long passes.

Test-only code, kept out of the wheel; pytest finds it through the ``pythonpath`` setting in
``pyproject.toml``.

By the hardware-in-the-loop tests the pytest process holds some 230,000 tracked objects
(module fixtures of the whole suite), and a full (generation 2) collection there was
measured at up to 180 ms: longer than the 100 ms sensor timeout of the PIL fault run, whose
board clock runs on in real time while the plant node is held up. A user's ``tflm-codegen
hil`` is a fresh process with a small heap; the suite's is not. Used around the plant
node's runs whose verdicts depend on the wall clock (sensor timeouts, real time).
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator

__all__ = ["without_collector_pauses"]


@contextlib.contextmanager
def without_collector_pauses() -> Iterator[None]:
    """Collect once, then freeze what is alive (:func:`gc.freeze`) for the block.

    Collections inside the block then scan only the objects created in it; afterwards the
    frozen objects are given back to the collector (:func:`gc.unfreeze`).
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
