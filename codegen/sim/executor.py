"""Where maps over independent work run: in this process, or on Dask workers.

Scenario sets (robust tuning, robustness maps) are maps over independent simulations and
evaluations. :class:`InProcess` runs them here; :class:`DaskExecutor` runs them on a
``dask.distributed`` cluster: a local one (one single-threaded worker process per core)
by default, or the scheduler at ``address`` of a cluster the user already has. Functions
and arguments must be picklable (module-level functions, dataclasses, arrays); large
arguments shared by many tasks are sent once with :meth:`Executor.share`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any, Protocol

__all__ = ["DaskExecutor", "Executor", "InProcess", "open_executor"]


class Executor(Protocol):
    """A map over independent calls."""

    workers: int

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]],
            done: Callable[[int], None] | None = None) -> list[Any]:
        """``[fn(*args) for args in calls]``, possibly in parallel, in order;
        ``done(k)`` each time another call has finished (``k`` of them so far)."""

    def share(self, value: Any) -> Any:
        """A handle to pass instead of ``value`` in many calls (the value itself here)."""

    def close(self) -> None:
        """Release the workers."""


class InProcess:
    """Runs every call in this process, one after the other."""

    workers = 1

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]],
            done: Callable[[int], None] | None = None) -> list[Any]:
        results = []
        for args in calls:
            results.append(fn(*args))
            if done is not None:
                done(len(results))
        return results

    def share(self, value: Any) -> Any:
        return value

    def close(self) -> None:
        return None


CONNECT_TIMEOUT_S = 10.0
"""How long a connection to a given scheduler may take, s (an OSError after that)."""


class DaskExecutor:
    """Runs calls on ``dask.distributed`` workers.

    Parameters
    ----------
    address : str, optional
        Scheduler address of an existing cluster (``tcp://host:8786``); default a local
        cluster of ``workers`` single-threaded processes.
    workers : int, optional
        Local workers (default: the number of CPUs). Ignored with ``address``.

    A local cluster listens on the loopback interface only, its (unauthenticated)
    dashboard included, on free ports.
    """

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        from dask.distributed import Client, LocalCluster

        self._cluster = None
        if address is None:
            self._cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                         threads_per_worker=1, processes=True,
                                         dashboard_address="127.0.0.1:0")
            self._client = Client(self._cluster)
        else:
            self._client = Client(address, timeout=CONNECT_TIMEOUT_S)
        self.workers = max(1, len(self._client.scheduler_info()["workers"]))

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]],
            done: Callable[[int], None] | None = None) -> list[Any]:
        futures = [self._client.submit(fn, *args, pure=False) for args in calls]
        if done is not None:
            from dask.distributed import as_completed

            for k, _ in enumerate(as_completed(futures), start=1):
                done(k)
        return self._client.gather(futures)

    def share(self, value: Any) -> Any:
        return self._client.scatter(value, broadcast=True)

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def open_executor(scheduler: str | None, workers: int | None) -> Executor:
    """``InProcess()`` for ``workers == 1`` without a scheduler, else a DaskExecutor."""
    if scheduler is None and workers == 1:
        return InProcess()
    return DaskExecutor(scheduler, workers)
