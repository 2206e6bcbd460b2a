"""The local Dask cluster of ``tune`` and ``report`` is reachable from this machine only."""

from __future__ import annotations

import ipaddress

import psutil

from tflm_codegen.sim.executor import DaskExecutor


def _listening(process: psutil.Process) -> list[str]:
    return [conn.laddr.ip for conn in process.net_connections(kind="inet")
            if conn.status == psutil.CONN_LISTEN]


def test_local_cluster_listens_on_loopback_only() -> None:
    """Scheduler, dashboard (unauthenticated: it shows and can stop the work), nanny and
    worker: every listening socket of this process and its children is on loopback."""
    executor = DaskExecutor(workers=1)
    try:
        me = psutil.Process()
        addresses = _listening(me)
        for child in me.children(recursive=True):
            addresses += _listening(child)
    finally:
        executor.close()
    assert len(addresses) >= 4, addresses          # scheduler, dashboard, nanny, worker
    assert all(ipaddress.ip_address(ip).is_loopback for ip in addresses), addresses
