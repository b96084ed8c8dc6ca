"""The local executor: each session in its own worker process, ``jobs`` at a time.

A fresh process per session (forked from a *forkserver* that has already imported gaitlab,
so starting one costs milliseconds, not the seconds of a new interpreter) gives every session
its own onnxruntime session and thread budget, frees its memory when it ends, and tells the
parent exactly which session a dying process was running: ``concurrent.futures``' process
pool, by contrast, breaks as a whole when one worker dies and cannot say whose task killed it.
A session whose process dies (killed, out of memory, a crash in native code) is started again,
up to ``max_attempts`` times, and only then reported failed.
"""

from __future__ import annotations

import logging
import multiprocessing
import multiprocessing.connection
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any, Protocol

from gaitlab.batch.task import FrameProgress, TaskResult, send_frames_to

log = logging.getLogger(__name__)

PRELOAD_MODULES: tuple[str, ...] = (
    "gaitlab.batch.task",
    "gaitlab.analyze.pipeline",
    "gaitlab.pose.onnx",
    "gaitlab.bags.read",
    "gaitlab.bags.sync",
    "gaitlab.gait",
    "gaitlab.report",
    "weasyprint",
)
"""Imported once by the forkserver, so that forked workers start warm: analyze imports these
lazily, which costs each fresh process seconds (bag reader, metrics, report, PDF; measured:
docs/measurements.md)."""


class Keyed(Protocol):
    """A task: anything picklable with a ``key``."""

    @property
    def key(self) -> str:
        """The session's key."""


@dataclass
class _Running:
    process: BaseProcess
    conn: Connection
    task: Any
    attempt: int
    started: float


def _child(conn: Connection, fn: Callable[[Any], TaskResult], task: Any) -> None:
    # The parent handles Ctrl-C and stops its children itself.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Frame progress travels on the result's pipe, before the result (the only sender is this
    # process's main thread, which runs the pose loop).
    send_frames_to(conn.send)
    try:
        result = fn(task)
        conn.send(result)
    except (BrokenPipeError, EOFError):
        pass  # the parent stopped listening (Ctrl-C): it cleans up after this session
    finally:
        conn.close()


def _context() -> multiprocessing.context.BaseContext:
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        ctx = multiprocessing.get_context("forkserver")
        preload = []
        for name in PRELOAD_MODULES:
            try:
                __import__(name)
            except (ImportError, OSError):  # OSError: WeasyPrint without its native libraries
                continue
            preload.append(name)
        ctx.set_forkserver_preload(preload)
        _start_forkserver_deaf_to_ctrl_c()
        return ctx
    return multiprocessing.get_context("spawn")


def _start_forkserver_deaf_to_ctrl_c() -> None:
    """Start the forkserver with SIGINT ignored: Ctrl-C during its preload is no traceback.

    The forkserver protects itself from Ctrl-C only after its preload; the parent stops the
    workers itself.
    """
    from multiprocessing import forkserver

    if threading.current_thread() is not threading.main_thread():
        forkserver.ensure_running()
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)


def _death_reason(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"killed by {name}"
    return f"exited with code {exitcode}"


def run_local(
    fn: Callable[[Any], TaskResult],
    tasks: Iterable[Any],
    /,
    *,
    jobs: int,
    on_result: Callable[[TaskResult], None],
    on_start: Callable[[Any, int], None] | None = None,
    on_progress: Callable[[FrameProgress], None] | None = None,
    max_attempts: int = 2,
) -> None:
    """Run ``fn(task)`` for every task in worker processes, ``jobs`` at a time.

    Parameters
    ----------
    fn : callable
        A picklable, module-level function returning a :class:`TaskResult`.
    tasks : iterable
        Picklable tasks with a ``key`` attribute.
    jobs : int
        Processes at a time.
    on_result : callable
        Called in the parent with each task's final result, in completion order.
    on_start : callable, optional
        Called in the parent as ``on_start(task, attempt)`` when a process starts.
    on_progress : callable, optional
        Called in the parent with each :class:`FrameProgress` a worker sends
        (``SessionTask.report_frames``).
    max_attempts : int
        Attempts per task when its process dies; after the last one the task is reported
        failed with the way its process died.
    """
    ctx = _context()
    queue: deque[tuple[Any, int]] = deque((task, 1) for task in tasks)
    # Keyed by the receiving end of each worker's pipe: it turns readable when the worker
    # sends its result, and (EOF) when the worker dies, so one wait covers both.
    running: dict[Connection, _Running] = {}
    try:
        while queue or running:
            while queue and len(running) < max(1, jobs):
                task, attempt = queue.popleft()
                receive, send = ctx.Pipe(duplex=False)
                process = ctx.Process(  # type: ignore[attr-defined]
                    target=_child, args=(send, fn, task), name=f"gaitlab-{task.key}"
                )
                process.start()
                send.close()
                running[receive] = _Running(process, receive, task, attempt, time.perf_counter())
                if on_start is not None:
                    on_start(task, attempt)
            for conn in multiprocessing.connection.wait(list(running)):
                assert isinstance(conn, Connection)
                message: Any = None
                try:
                    message = conn.recv()
                except Exception:  # EOF: it died; a torn pickle: it died while sending
                    message = None
                if isinstance(message, FrameProgress):
                    if on_progress is not None:
                        on_progress(message)
                    continue
                result: TaskResult | None = message
                job = running.pop(conn)
                conn.close()
                job.process.join()
                if result is not None:
                    on_result(result)
                    continue
                how = _death_reason(job.process.exitcode)
                if job.attempt < max_attempts:
                    log.warning(
                        "worker for session %s %s; starting it again", job.task.key, how
                    )
                    queue.appendleft((job.task, job.attempt + 1))
                else:
                    on_result(
                        TaskResult(
                            job.task.key,
                            False,
                            f"worker process {how} (attempt {job.attempt} of {max_attempts})",
                            elapsed_s=time.perf_counter() - job.started,
                        )
                    )
    finally:
        for job in running.values():
            job.process.terminate()
        for job in running.values():
            job.process.join(timeout=5)
            if job.process.is_alive():
                job.process.kill()
                job.process.join()
            job.conn.close()
