"""One session's work, as it runs in a worker process (local pool or Dask worker).

A :class:`SessionTask` is plain, picklable data; :func:`run_session_task` analyses it and
returns a :class:`TaskResult` instead of raising, so one failing session never stops the
others. The same function runs under both executors, so their results are the same.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import errno
import gc
import logging
import os
import resource
import shutil
import socket
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitlab.errors import GaitlabError
from gaitlab.io.atomic import claim_path, output_claim

log = logging.getLogger(__name__)

THREAD_ENV_VARS: tuple[str, ...] = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
)


@dataclass(frozen=True)
class SessionTask:
    """What a worker needs to analyse one session.

    Attributes
    ----------
    key : str
        The session's key in the batch (its folder relative to the batch output).
    input_path : str
        The bag file or folder.
    out_dir : str
        The session folder to write (atomically, by ``analyze_session``).
    config : object
        The ``AnalyzeConfig`` (with its thread budget already set).
    metadata : dict
        Passed to ``analyze_session(metadata=…)``; lands in ``run.json["session"]``.
    threads : int
        CPU threads this session may use (onnxruntime, OpenCV, BLAS).
    progress : bool
        Let analyze draw its bar over frame sets on stderr (one session at a time only).
    report_frames : bool
        Send the session's frame-set progress to the batch's parent process
        (:class:`FrameProgress`): through the local pool's pipe, or on a Dask cluster as
        events of ``progress_topic``.
    progress_topic : str or None
        The Dask event topic the parent subscribes to (``Worker.log_event``).
    failed_dir : str or None
        Where a failed attempt's partial outputs go (``OUT/failed/<key>``).
    expected : Expected or None
        What an up-to-date result of this session records: an attempt that finds one in
        place (an earlier batch's attempt finished it meanwhile) does not analyse it again.
    """

    key: str
    input_path: str
    out_dir: str
    config: Any
    metadata: dict[str, Any] = field(default_factory=dict)
    threads: int = 1
    progress: bool = False
    report_frames: bool = False
    progress_topic: str | None = None
    failed_dir: str | None = None
    expected: Expected | None = None


@dataclass(frozen=True)
class Expected:
    """What the batch's resume check asks of a session's result.

    See :func:`gaitlab.batch.resume.resume_decision`.
    """

    input_sha256: str
    config_fingerprint: str
    model_sha256: tuple[str, ...]


FINISHED_MEANWHILE = (
    "finished by an earlier attempt whose worker or client died before it reported "
    "(not analysed again)"
)
"""The reason of an ``ok`` result whose session this attempt found already done."""

def session_lock_path(out_dir: Path, /) -> Path:
    """The lock file beside a session folder (:func:`~gaitlab.io.atomic.claim_path`)."""
    return claim_path(out_dir)


def session_lock(out_dir: Path, /, *, wait: bool = True) -> contextlib.AbstractContextManager[bool]:
    """Hold the session's lock while its folder and temporaries are worked on.

    Every attempt at a session holds it (:func:`~gaitlab.io.atomic.output_claim` on the
    session folder), so an attempt of an earlier batch whose client was killed (it runs on,
    orphaned, in its worker) and the new batch's attempt never write the session at once, and
    the new batch never removes the temporaries of an attempt that is still writing them.
    ``analyze_session``, called under it, claims the same folder again (the claim is
    re-entrant within a process).
    """
    return output_claim(Path(out_dir), wait=wait)


@dataclass(frozen=True)
class FrameProgress:
    """How far a worker is through one session: frame sets read of those expected.

    Attributes
    ----------
    key : str
        The session's key.
    done : int
        Frame sets through the pose stages so far.
    total : int or None
        Frame sets expected (the reference depth stream's message count); None when unknown.
    """

    key: str
    done: int
    total: int | None

    def to_event(self) -> dict[str, Any]:
        """As a Dask event message (plain msgpack types)."""
        return {"key": self.key, "done": self.done, "total": self.total}

    @classmethod
    def from_event(cls, message: Any) -> FrameProgress:
        """From :meth:`to_event`'s message."""
        total = message.get("total")
        return cls(str(message["key"]), int(message["done"]), None if total is None else int(total))


_frame_sink: Callable[[FrameProgress], None] | None = None


def send_frames_to(sink: Callable[[FrameProgress], None] | None, /) -> None:
    """Where this worker process sends frame progress (the local pool's pipe); None: nowhere."""
    global _frame_sink
    _frame_sink = sink


def _frame_reporter(task: SessionTask, /) -> Callable[[int, int | None], None] | None:
    """``analyze_session``'s ``on_frames`` for a task: to the pool's pipe or as Dask events."""
    if not task.report_frames:
        return None
    key = task.key
    sink = _frame_sink
    if sink is not None:
        return lambda done, total: sink(FrameProgress(key, done, total))
    if task.progress_topic is None:
        return None
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not running on a Dask worker
        return None
    topic = task.progress_topic
    return lambda done, total: worker.log_event(topic, FrameProgress(key, done, total).to_event())


@dataclass(frozen=True)
class TaskResult:
    """How one attempt at a session ended.

    Attributes
    ----------
    key : str
        The session's key.
    ok : bool
        Whether the session folder was written.
    reason : str or None
        One-line reason of a failure.
    detail : str or None
        The traceback of an unexpected error (for the batch's log folder).
    elapsed_s : float
        Wall time of the attempt, s.
    peak_rss_mb : float
        Peak resident memory of the worker process so far, MiB.
    worker : str
        ``host:pid`` of the process that ran it.
    cpu_s : float
        CPU time (user + system, all threads) of the attempt, s.
    rss_after_mb : float
        Resident memory of the worker process after the attempt (:func:`rss_after_session_mb`),
        MiB: flat over a batch unless sessions leave something behind.
    """

    key: str
    ok: bool
    reason: str | None = None
    detail: str | None = None
    elapsed_s: float = 0.0
    peak_rss_mb: float = 0.0
    worker: str = ""
    cpu_s: float = 0.0
    rss_after_mb: float = 0.0


def with_threads(config: Any, threads: int, /) -> Any:
    """A copy of an ``AnalyzeConfig`` whose onnxruntime thread budget is ``threads``.

    The budget field is ``threads`` (or ``intra_op_threads``); a config without such a field
    is returned unchanged.
    """
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        names = {f.name for f in dataclasses.fields(config)}
        for name in ("threads", "intra_op_threads", "n_threads"):
            if name in names:
                return dataclasses.replace(config, **{name: threads})
    return config


def clean_partials(out_dir: Path, /) -> list[Path]:
    """Remove what a killed earlier attempt left beside a session folder.

    ``gaitlab.io.atomic`` names its temporaries ``.<name>.partial-*`` and ``.<name>.old-*``;
    a process killed with SIGKILL cannot remove them. Only the session's own leftovers are
    touched, and only while no attempt at it runs (its :func:`session_lock` is free): the
    batch's parent process calls this before it starts a session and after all its attempts
    have ended; an orphaned attempt of an earlier batch still writing keeps its temporaries.

    Returns
    -------
    list of Path
        What was removed.
    """
    out_dir = Path(out_dir)
    if not out_dir.parent.is_dir():
        return []
    try:
        with session_lock(out_dir, wait=False) as held:
            return _remove_partials(out_dir) if held else []
    except OSError:  # a read-only or full folder: nothing can be removed, nor was written
        return []


def _remove_partials(out_dir: Path, /) -> list[Path]:
    """:func:`clean_partials` for the holder of the session's lock."""
    removed: list[Path] = []
    for pattern in (f".{out_dir.name}.partial-*", f".{out_dir.name}.old-*"):
        for leftover in out_dir.parent.glob(pattern):
            if leftover.is_dir() and not leftover.is_symlink():
                shutil.rmtree(leftover, ignore_errors=True)
            else:
                with contextlib.suppress(FileNotFoundError):
                    leftover.unlink()
            removed.append(leftover)
    return removed


def set_thread_budget(threads: int, /) -> None:
    """Limit the numeric libraries of this process to ``threads`` threads."""
    for var in THREAD_ENV_VARS:
        os.environ[var] = str(threads)
    try:
        import cv2

        cv2.setNumThreads(threads)
    except ImportError:  # pragma: no cover - OpenCV is a runtime dependency
        pass


def peak_rss_mb() -> float:
    """Peak resident set size of this process, MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def rss_after_session_mb() -> float:
    """Resident set size of this process now, MiB, once what a finished session left is freed.

    A Dask worker lives for the whole batch: the garbage is collected and glibc's allocator is
    asked to return free memory to the system (``malloc_trim``), so the figure shows what a
    session keeps, not what the allocator holds on to. ``0.0`` where ``/proc`` is missing.
    """
    gc.collect()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, ValueError, IndexError):
        return 0.0
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def run_session_task(task: SessionTask, /) -> TaskResult:
    """Analyse one session; never raises for a session's own failure.

    Parameters
    ----------
    task : SessionTask

    Returns
    -------
    TaskResult
        See :func:`session_result`.
    """
    return session_result(task, _analyze)


def _analyze(task: SessionTask, /) -> None:
    from gaitlab.analyze import analyze_session

    analyze_session(
        Path(task.input_path),
        Path(task.out_dir),
        config=with_threads(task.config, task.threads),
        overwrite=True,
        progress=task.progress,
        metadata=task.metadata,
        on_frames=_frame_reporter(task),
        keep_partial=task.failed_dir,
    )


def finished_meanwhile(task: SessionTask, /) -> bool:
    """Whether the session's folder is complete and up to date (``task.expected``)."""
    if task.expected is None:
        return False
    from gaitlab.batch.resume import resume_decision

    e = task.expected
    return not resume_decision(
        Path(task.out_dir), input_sha256=e.input_sha256, config_fingerprint=e.config_fingerprint,
        model_sha256=e.model_sha256, metadata=task.metadata,
    ).run


def session_result(task: SessionTask, work: Callable[[SessionTask], None], /) -> TaskResult:
    """Run ``work(task)`` (write the session folder) as one attempt; never raise for its failure.

    The steps: limit the threads; take the session's lock (:func:`session_lock`, waiting for
    an orphaned earlier attempt); stop when that attempt finished the session
    (:data:`FINISHED_MEANWHILE`); remove what killed attempts left; do the work.

    Returns
    -------
    TaskResult
        ``ok`` with the folder written (or found finished meanwhile: ``reason`` says so), or
        the one-line reason (a ``GaitlabError``'s message, ``cannot read or write …`` for an
        ``OSError``, or ``internal error: Type: message`` with the traceback in ``detail``).
    """
    start, cpu_start = time.perf_counter(), _cpu_s()
    worker = f"{socket.gethostname()}:{os.getpid()}"

    def result(ok: bool, reason: str | None = None, detail: str | None = None) -> TaskResult:
        elapsed_s, cpu_s = time.perf_counter() - start, _cpu_s() - cpu_start
        return TaskResult(task.key, ok, reason, detail, elapsed_s, peak_rss_mb(), worker, cpu_s,
                          rss_after_session_mb())

    set_thread_budget(task.threads)
    out_dir = Path(task.out_dir)
    try:
        with session_lock(out_dir):
            if finished_meanwhile(task):
                return result(True, FINISHED_MEANWHILE)
            _remove_partials(out_dir)
            work(task)
    except GaitlabError as err:
        cause = err.__cause__
        if isinstance(cause, OSError) and cause.errno in _WRITE_ERRORS:  # one wording for all
            return result(False, _os_reason(cause, out_dir, task.input_path))
        return result(False, str(err).splitlines()[0] if str(err) else type(err).__name__)
    except OSError as err:  # a full or read-only disk, a vanished input: not a bug
        return result(False, _os_reason(err, out_dir, task.input_path))
    except Exception as err:  # one session's bug must not stop the batch; logged in full
        first = str(err).splitlines()[0] if str(err) else ""
        return result(False, f"internal error: {type(err).__name__}: {first}",
                      traceback.format_exc())
    return result(True)


_WRITE_ERRORS = frozenset({errno.ENOSPC, errno.EROFS, errno.EDQUOT})
"""The errors only a write can meet: they name the session folder, not the file (a temporary
one, or none when an open file is written)."""


def _os_reason(err: OSError, out_dir: Path, input_path: str, /) -> str:
    """One line for an attempt's ``OSError``, naming the file it concerns.

    A full, read-only or over-quota disk and the session's lock name the session folder.
    """
    why = err.strerror or str(err)
    lock = err.filename is not None and Path(err.filename) == session_lock_path(out_dir)
    if lock or err.errno in _WRITE_ERRORS:
        return f"cannot write session folder {out_dir}: {why}"
    if err.filename is None:
        return f"cannot read {input_path} or write {out_dir}: {why}"
    return f"cannot read or write {err.filename}: {why}"
