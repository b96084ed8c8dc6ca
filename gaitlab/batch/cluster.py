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

Each session runs in a fresh child process of its worker (:func:`in_a_child_process`, the
local pool's machinery), so nothing a session leaves in native memory accumulates in the
long-lived worker and a native crash takes only the child (started again once, as locally).
That needs workers that are not daemonic processes, which multiprocessing refuses children:
start them with ``DASK_DISTRIBUTED__WORKER__DAEMON=False`` in their environment (as
:func:`local_cluster` does). In a daemonic worker a session runs in the worker itself.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from gaitlab.batch.task import FrameProgress, TaskResult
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
    on_progress: Callable[[FrameProgress], None] | None = None,
    progress_topic: str | None = None,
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
    on_progress : callable, optional
        Called with each :class:`FrameProgress` the workers publish on ``progress_topic``
        (``Worker.log_event``; the tasks must carry the topic). It runs in the client's event
        loop thread, not in the caller's.
    progress_topic : str, optional
        The event topic to subscribe to.
    """
    distributed = _require_distributed()
    tasks = list(tasks)
    if not tasks:
        return
    token = uuid.uuid4().hex[:8]
    futures = [
        client.submit(in_a_child_process, fn, task, key=f"gaitlab-session-{token}-{i}",
                      pure=False)
        for i, task in enumerate(tasks)
    ]
    by_key = {f.key: t for f, t in zip(futures, tasks, strict=True)}
    subscribed = on_progress is not None and progress_topic is not None
    if subscribed:
        report = on_progress

        def handler(event: tuple[float, Any]) -> None:
            assert report is not None
            report(FrameProgress.from_event(event[1]))

        client.subscribe_topic(progress_topic, handler)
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
        if subscribed:
            client.unsubscribe_topic(progress_topic)


def in_a_child_process(fn: Callable[[Any], TaskResult], task: Any, /) -> TaskResult:
    """Run ``fn(task)`` in a fresh child process of this Dask worker; its result.

    The child comes from the local pool (:func:`gaitlab.batch.pool.run_local`: forkserver,
    one attempt more when it dies); its frame progress is published as the worker's events of
    ``task.progress_topic``. In a daemonic worker process (Dask's default) ``fn`` runs here.
    """
    import multiprocessing

    if multiprocessing.current_process().daemon:
        return fn(task)
    from gaitlab.batch.pool import run_local

    results: list[TaskResult] = []
    run_local(fn, [task], jobs=1, on_result=results.append, on_progress=_publisher(task))
    return results[0]


def _publisher(task: Any, /) -> Callable[[FrameProgress], None] | None:
    """Publish a child's frame progress as this worker's events (what the client follows)."""
    topic = getattr(task, "progress_topic", None)
    if topic is None:
        return None
    from distributed import get_worker

    worker = get_worker()
    return lambda message: worker.log_event(topic, message.to_event())


def _dask_command() -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("dask")
    if found is None:
        raise GaitlabError("the `dask` command is not installed (pip install 'gaitlab[cluster]')")
    return [found]


def _scheduler_address(path: Path) -> str | None:
    try:
        return str(json.loads(path.read_text())["address"])
    except (OSError, ValueError, KeyError):
        return None


@contextlib.contextmanager
def local_cluster(
    *,
    n_workers: int = 2,
    threads_per_worker: int = 1,
    env: Mapping[str, str] | None = None,
    log_dir: Path | None = None,
    timeout_s: float = 120.0,
) -> Iterator[str]:
    """A Dask cluster on this machine's loopback, in separate processes.

    ``dask scheduler`` and ``dask worker`` are started as a cluster's would be, for trying
    ``--scheduler`` on one machine, the tests and the benchmark.

    Parameters
    ----------
    n_workers : int
        Worker processes (each with a nanny that restarts it when it dies).
    threads_per_worker : int
        Task threads per worker.
    env : mapping, optional
        Environment of the processes (default: this one's).
    log_dir : Path, optional
        Where the processes' logs go (default: a temporary folder, removed afterwards).
    timeout_s : float
        How long to wait for the scheduler and all workers, s.

    Yields
    ------
    str
        The scheduler's ``tcp://127.0.0.1:PORT``.

    Raises
    ------
    GaitlabError
        When dask is not installed or the cluster does not come up in time.
    """
    distributed = _require_distributed()
    command = _dask_command()
    own_logs = log_dir is None
    logs = Path(tempfile.mkdtemp(prefix="gaitlab-dask-")) if log_dir is None else Path(log_dir)
    logs.mkdir(parents=True, exist_ok=True)
    scheduler_file = logs / "scheduler.json"
    scheduler_file.unlink(missing_ok=True)
    environment = dict(os.environ if env is None else env)
    # sessions in child processes of the workers (in_a_child_process)
    environment.setdefault("DASK_DISTRIBUTED__WORKER__DAEMON", "False")
    procs: list[subprocess.Popen[bytes]] = []
    handles = []
    try:
        handle = (logs / "scheduler.log").open("wb")
        handles.append(handle)
        procs.append(
            subprocess.Popen(
                [*command, "scheduler", "--host", "127.0.0.1", "--port", "0",
                 "--no-dashboard", "--scheduler-file", str(scheduler_file)],
                env=environment, stdout=subprocess.DEVNULL, stderr=handle,
            )
        )
        deadline = time.monotonic() + timeout_s
        address = None
        while address is None:
            if time.monotonic() > deadline or procs[0].poll() is not None:
                raise GaitlabError(
                    f"the local Dask scheduler did not start (log: {logs / 'scheduler.log'})"
                )
            time.sleep(0.1)
            address = _scheduler_address(scheduler_file)
        for i in range(n_workers):
            handle = (logs / f"worker{i}.log").open("wb")
            handles.append(handle)
            procs.append(
                subprocess.Popen(
                    [*command, "worker", address, "--nthreads", str(threads_per_worker),
                     "--no-dashboard", "--host", "127.0.0.1", "--name", f"worker{i}"],
                    env=environment, stdout=subprocess.DEVNULL, stderr=handle,
                )
            )
        with distributed.Client(address, timeout=timeout_s) as client:
            try:
                client.wait_for_workers(n_workers, timeout=timeout_s)
            except TimeoutError as err:
                raise GaitlabError(
                    f"the local Dask workers did not start in {timeout_s:.0f} s (logs: {logs})"
                ) from err
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for handle in handles:
            handle.close()
        if own_logs:
            shutil.rmtree(logs, ignore_errors=True)
