"""The Dask executor: the batch's session tasks on a ``dask.distributed`` cluster.

The tasks and the per-session function are the local executor's (:mod:`gaitlab.batch.task`),
so a Dask run writes the same session folders as a local one. The workers must see the inputs
and the output folder at the same paths as the submitting machine (a shared file system);
the parent process alone writes the history database.

A session whose worker dies is rescheduled by Dask's scheduler on another worker (up to
``distributed.scheduler.allowed-failures`` times, default 3; then it is reported failed with
Dask's ``KilledWorker``). Start workers with one thread each (``dask worker tcp://… --nthreads
1 --nworkers N``): a session is one task, and its onnxruntime thread budget is the host's cores
divided by the worker threads on that host.
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Callable, Iterable
from typing import Any

from gaitlab.batch.task import TaskResult
from gaitlab.errors import GaitlabError, InputError

log = logging.getLogger(__name__)


def _require_distributed() -> Any:
    try:
        import distributed
    except ImportError as err:
        raise GaitlabError(
            "--scheduler needs dask.distributed, which is not installed "
            "(pip install 'gaitlab[cluster]')"
        ) from err
    return distributed


def connect(address: str, /, *, timeout_s: float = 15.0) -> Any:
    """Connect to a Dask scheduler.

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT``.
    timeout_s : float
        How long to wait for the scheduler, s.

    Returns
    -------
    distributed.Client

    Raises
    ------
    InputError
        When the address is malformed or the scheduler does not answer, or has no worker.
    """
    distributed = _require_distributed()
    if "://" not in address:
        raise InputError(f"--scheduler must look like tcp://HOST:PORT, got {address!r}")
    try:
        client = distributed.Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError(
            f"cannot reach the Dask scheduler at {address} within {timeout_s:.0f} s: {err}"
        ) from err
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (TimeoutError, OSError) as err:
        client.close()
        raise InputError(
            f"the Dask scheduler at {address} has no worker after {timeout_s:.0f} s "
            "(start some with `dask worker ADDRESS --nthreads 1`)"
        ) from err
    return client


def cluster_thread_budget(client: Any, /) -> int:
    """CPU threads per session: per host, its cores over its worker threads; the smallest.

    Parameters
    ----------
    client : distributed.Client

    Returns
    -------
    int
        At least 1.
    """
    workers = client.scheduler_info(n_workers=-1)["workers"]
    cores = client.run(os.cpu_count)
    threads_per_host: dict[str, int] = {}
    cores_per_host: dict[str, int] = {}
    for address, info in workers.items():
        host = info.get("host", address)
        threads_per_host[host] = threads_per_host.get(host, 0) + int(info.get("nthreads", 1))
        cores_per_host[host] = int(cores.get(address) or 1)
    budgets = [max(1, cores_per_host[h] // max(1, n)) for h, n in threads_per_host.items()]
    return min(budgets) if budgets else 1


def run_dask(
    fn: Callable[[Any], TaskResult],
    tasks: Iterable[Any],
    /,
    *,
    client: Any,
    on_result: Callable[[TaskResult], None],
) -> None:
    """Run ``fn(task)`` for every task on the cluster; ``on_result`` gets each result.

    Parameters
    ----------
    fn : callable
        A picklable function returning a :class:`TaskResult` (it reports a session's own
        failure instead of raising).
    tasks : iterable
        Picklable tasks with a ``key``.
    client : distributed.Client
    on_result : callable
        Called in this process with each task's result, in completion order; a task that Dask
        could not run (its workers kept dying) comes back as a failed result with the reason.
    """
    distributed = _require_distributed()
    tasks = list(tasks)
    if not tasks:
        return
    token = uuid.uuid4().hex[:8]
    futures = [
        client.submit(fn, task, key=f"gaitlab-session-{token}-{i}", pure=False)
        for i, task in enumerate(tasks)
    ]
    by_key = {f.key: t for f, t in zip(futures, tasks, strict=True)}
    try:
        for future in distributed.as_completed(futures, loop=client.loop):
            task = by_key[future.key]
            try:
                result = future.result()
            except distributed.KilledWorker as err:
                result = TaskResult(
                    task.key, False, f"every Dask worker that ran it died ({err})"
                )
            except Exception as err:  # a task that Dask itself could not run
                first = str(err).splitlines()[0] if str(err) else ""
                result = TaskResult(
                    task.key, False, f"Dask could not run it: {type(err).__name__}: {first}"
                )
            on_result(result)
    finally:
        client.cancel(futures)
