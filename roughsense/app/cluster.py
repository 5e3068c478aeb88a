"""The Dask cluster behind ``roughsense batch`` and tiled maps: a client given by the caller, a
client of an existing scheduler, or a local cluster of worker processes on the loopback.

    >>> with cluster_client(workers=2) as client:          # LocalCluster on 127.0.0.1
    ...     client.submit(...)
    >>> with cluster_client(scheduler="tcp://10.0.0.5:8786") as client:   # a real cluster
    ...     ...

The local cluster: ``workers`` processes (default: one per core) of one thread each, bound to
127.0.0.1 (the scheduler's HTTP routes on a free loopback port); the memory of the machine shared between them (a worker past 95 %
of its share is restarted by its nanny, and its task reported as killed); BLAS and OpenMP
single-threaded in each, numba's threads the cores divided among the workers. A task whose
worker process dies is reported failed and not retried (``allowed-failures`` 0: a task that
killed its worker by memory would kill the next one too); a worker gets a task only when its
thread is free (``worker-saturation`` 1.0), so a worker that dies takes no queued task with it.
An existing scheduler keeps its own settings. Dask's own log lines below warnings are silenced.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

from roughsense.errors import ArgumentError


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def worker_env(n_workers: int) -> dict[str, str]:
    """The environment of each local worker process: one BLAS / OpenMP thread, numba's threads
    the cores shared out, no progress bars."""
    per = str(max(1, default_workers() // max(1, n_workers)))
    return {
        "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "NUMBA_NUM_THREADS": per,
        "ROUGHSENSE_PROGRESS": "0",
    }


@contextlib.contextmanager
def cluster_client(
    client=None,
    workers: int | None = None,
    scheduler: str | None = None,
    memory_limit: str | float | int = "auto",
) -> Iterator:
    """A ``distributed.Client``: ``client`` as given (not closed here), or one of ``scheduler``
    (an address such as ``tcp://host:8786``, or a scheduler file ``*.json``), or of a new local
    cluster of ``workers`` processes (closed on exit)."""
    if client is not None:
        if workers is not None or scheduler is not None:
            raise ArgumentError("give a Dask client, or workers / a scheduler address, not both")
        yield client
        return
    if workers is not None and scheduler is not None:
        raise ArgumentError("--workers starts a local cluster, --scheduler uses an existing one: give one")
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError as e:  # a broken installation
        raise ArgumentError(f"batch and tiled maps need dask[distributed] ({e})") from None
    if scheduler is not None:
        kw = {"scheduler_file": scheduler} if str(scheduler).endswith(".json") else {"address": scheduler}
        try:
            c = Client(timeout="20s", **kw)
        except (OSError, TimeoutError) as e:
            raise ArgumentError(f"cannot reach the Dask scheduler {scheduler}: {e}") from None
        try:
            yield c
        finally:
            c.close()
        return
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise ArgumentError(f"--workers {n}: expected at least 1 worker process")
    settings = {
        "distributed.scheduler.allowed-failures": 0,
        "distributed.scheduler.worker-saturation": 1.0,
        "distributed.admin.tick.limit": "30s",  # a long numba compile is no event-loop stall worth a log
    }
    from roughsense.app.signals import held

    cluster = c = None
    with dask.config.set(settings):
        try:
            with held():  # a signal while the cluster starts: raised once it is up, then closed
                cluster = LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    # the scheduler's HTTP routes (and the dashboard where bokeh is installed) on a
                    # free loopback port: None would still bind 127.0.0.1:8787, and warn when taken
                    dashboard_address="127.0.0.1:0",
                    memory_limit=memory_limit,
                    env=worker_env(n),
                    silence_logs=40,
                )
                c = Client(cluster)
        except BaseException:
            for x in (c, cluster):
                if x is not None:
                    with contextlib.suppress(Exception):
                        x.close()
            raise
    try:
        yield c
    finally:
        with contextlib.suppress(Exception):
            c.close()
        with contextlib.suppress(Exception):
            cluster.close()


def worker_name() -> str:
    """The address of the Dask worker running the calling task (``host/pid`` outside a worker)."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        import socket

        return f"{socket.gethostname()}/{os.getpid()}"


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far [MB] (NaN where unknown)."""
    try:
        import resource
        import sys

        kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return kb / (1 << 20) if sys.platform == "darwin" else kb / 1024.0
    except (ImportError, OSError):
        return float("nan")


__all__ = ["cluster_client", "default_workers", "peak_rss_mb", "worker_env", "worker_name"]
