"""Sweeps on a Dask distributed cluster: ``--scheduler local:N`` or ``tcp://HOST:PORT``.

``dask_executor(scheduler)`` is a context manager giving a ``concurrent.futures.Executor`` for
``run_sweep``/``run_study``: ``local:N`` starts a ``LocalCluster`` of ``N`` worker processes (one
thread each) on this machine; ``tcp://HOST:PORT`` (or ``tls://``) connects to a running scheduler
within ``timeout`` seconds, or raises ``ValueError`` saying so.  The cluster's workers evaluate
the batches; a worker that dies mid-batch loses that batch only, which the scheduler runs again
on another worker (Dask's ``allowed-failures``, 3 by default); the driver alone writes the file.
"""

from __future__ import annotations

import contextlib
import re

from quantgraph._extras import require

CONNECT_TIMEOUT = 10.0   # seconds to reach a scheduler


def parse_scheduler(scheduler: str) -> tuple[str, int | str]:
    """``("local", N)`` or ``("address", "tcp://HOST:PORT")``; anything else is refused."""
    if not isinstance(scheduler, str):
        raise TypeError(f"scheduler must be a string, got {type(scheduler).__name__}")
    local = re.fullmatch(r"local:(\d+)", scheduler)
    if local:
        workers = int(local.group(1))
        if not 1 <= workers <= 256:
            raise ValueError(f"scheduler local:N takes 1 to 256 workers, got {workers}")
        return "local", workers
    address = re.fullmatch(r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+):(\d+)", scheduler)
    if address:
        port = int(address.group(3))
        if not 1 <= port <= 65535:
            raise ValueError(f"scheduler port must be in 1 … 65535, got {port}")
        return "address", scheduler
    raise ValueError(f"scheduler must be local:N (N worker processes here) or tcp://HOST:PORT (a running Dask "
                     f"scheduler; an IPv6 host in brackets), got {scheduler!r}")


@contextlib.contextmanager
def dask_executor(scheduler: str, timeout: float = CONNECT_TIMEOUT):
    """A Dask client's executor for ``scheduler`` (see the module docstring), closed on exit."""
    kind, where = parse_scheduler(scheduler)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not 0 < timeout < float("inf"):
        raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
    distributed = require("distributed", "cluster", "a sweep on a Dask cluster (--scheduler)")
    cluster = None
    if kind == "local":
        cluster = distributed.LocalCluster(n_workers=where, threads_per_worker=1, processes=True,
                                           dashboard_address=None)
        client = distributed.Client(cluster, timeout=timeout)
    else:
        try:
            client = distributed.Client(where, timeout=timeout)
        except (OSError, TimeoutError) as err:
            raise ValueError(f"cannot reach the Dask scheduler at {where} within {timeout:g} s "
                             f"({type(err).__name__}: {err}); start one with `dask scheduler` and workers "
                             "with `dask worker ADDRESS`, or use --scheduler local:N") from None
    try:
        yield client.get_executor()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
