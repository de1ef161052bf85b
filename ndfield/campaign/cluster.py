"""Where a campaign runs: a LocalCluster sized to this machine, or an existing scheduler.

A room's step is one CPU-bound task (torch, NumPy, OpenCV), so a worker runs
one task at a time and each task gets ``cores / tasks running on its host``
threads: more threads than cores would only make the tasks fight over them.

* :func:`local_layout` - workers and threads per task for this machine;
* :func:`open_client` - a connected :class:`distributed.Client` (a new
  :class:`distributed.LocalCluster`, or ``tcp://HOST:PORT`` of a running
  scheduler, e.g. one started by dask-jobqueue or on Kubernetes);
* :func:`task_threads` - threads per task on the workers of a running cluster;
* :func:`dashboard_link` - the Dask dashboard's address, when one is served.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator

__all__ = ["local_layout", "open_client", "task_threads", "dashboard_link", "usable_cores"]

#: Thread-pool variables the worker processes start with.
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity) [-]."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def local_layout(rooms: int, workers: int | None = None) -> tuple[int, int]:
    """Workers and threads per task for a LocalCluster on this machine.

    Parameters
    ----------
    rooms : int
        Rooms with work to do (no more workers than that are useful).
    workers : int, optional
        Worker processes asked for (default: one per core, at most ``rooms``).

    Returns
    -------
    workers, threads : int
        Worker processes (one task at a time each) and threads per task;
        ``workers * threads`` never exceeds the cores when ``workers`` is the default.
    """
    cores = usable_cores()
    if workers is None:
        workers = max(1, min(cores, rooms))
    if workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    return workers, max(1, cores // workers)


def _cpu_count() -> int:
    return usable_cores()


def task_threads(client) -> int:  # noqa: ANN001 - distributed.Client
    """Threads per task on a running cluster: the fewest cores per task slot of any host."""
    cores = client.run(_cpu_count)
    workers = client.scheduler_info(n_workers=-1)["workers"]
    slots: dict[str, int] = {}
    for info in workers.values():
        slots[info["host"]] = slots.get(info["host"], 0) + int(info["nthreads"])
    per_host = {workers[a]["host"]: n for a, n in cores.items() if a in workers}
    shares = [per_host[host] // max(1, n) for host, n in slots.items() if host in per_host]
    return max(1, min(shares, default=1))


def _has_bokeh() -> bool:
    """Whether bokeh, which draws the dashboard's pages, is installed."""
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


@contextlib.contextmanager
def open_client(
    *,
    rooms: int,
    workers: int | None = None,
    scheduler: str | None = None,
    memory_limit: str | None = "auto",
) -> Iterator[tuple[object, int]]:
    """Connect to ``scheduler`` or start a LocalCluster; yield ``(client, threads per task)``.

    Parameters
    ----------
    rooms : int
        Rooms with work to do (sizes the LocalCluster).
    workers : int, optional
        Worker processes of the LocalCluster (ignored with ``scheduler``).
    scheduler : str, optional
        Address of a running scheduler, e.g. ``tcp://10.0.0.5:8786``.
    memory_limit : str, optional
        Memory limit per LocalCluster worker (Dask's syntax, default ``auto``:
        the machine's memory shared among the workers).
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client, task_threads(client)
        return
    n_workers, threads = local_layout(rooms, workers)
    env = {name: str(threads) for name in _THREAD_VARIABLES}
    with (
        LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # any free port: never another campaign's 8787
            silence_logs=logging.CRITICAL,  # a failed room is reported once, by the runner
            memory_limit=memory_limit,
            env=env,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client, threads


def dashboard_link(client) -> str | None:  # noqa: ANN001 - distributed.Client
    """The dashboard's URL, or None when the scheduler serves none (bokeh missing)."""
    try:
        services = client.scheduler_info()["services"]
    except (KeyError, TypeError):
        return None
    return client.dashboard_link if "dashboard" in services and _has_bokeh() else None
