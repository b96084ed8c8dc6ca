"""Run a batch: find the sessions, decide what to (re)do, run it in parallel, index the results.

Output folder layout::

    OUT/
      sessions/<patient>/<date>_<name>/   one session folder per session (what analyze writes)
      gaitlab-history.sqlite              the patient-history index (gaitlab.batch.history)
      index.html                          every session with its key figures and links
      sessions.csv                        one row per session, the summary columns
      batch.json                          the last batch: every session's outcome and reason
      logs/<key>.log                      tracebacks of unexpected errors
      failed/<patient>/<date>_<name>/     a failed session's failure.json and what it wrote
                                          before it failed (removed once the session is done)
      .gaitlab-output.json                gaitlab's marker: what the batch wrote here

``OUT`` must be empty or a batch's own folder: one holding any file gaitlab did not write (a
user's ``index.html``) is refused before anything is written (:func:`prepare_output`), and the
marker lists every file and session folder the batch writes, as the batch writes them.

``<patient>`` and ``<name>`` are :func:`~gaitlab.batch.discover.safe_name` of the patient id
and of the session's path relative to the input, so no metadata can place a file outside
``OUT``; a session without a patient id goes to ``_no-patient-id/``, one without a date is
``undated_<name>``.

Missing patient id or date (see :mod:`gaitlab.batch.discover`): the session is still analysed
(the gait analysis does not need them) but it is listed as *missing metadata* in the summary,
its report says "not given", and it cannot appear in a patient's history; with
``strict_metadata`` it fails instead, without being analysed.

Duplicates: a session listed twice (the same path, or a copy with the same checksum) is
analysed once; the repeat is *skipped* with the reason, or *failed* when its metadata disagree
(the same recording cannot belong to two patients or dates).
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import hashlib
import json
import logging
import os
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, Literal

from gaitlab import layout
from gaitlab.batch.discover import METADATA_FIELDS, SessionSpec, discover, safe_name
from gaitlab.batch.history import (
    DB_NAME,
    FAILED_FOLDER,
    FAILURE_FILE,
    SESSIONS_FOLDER,
    HistoryIndex,
    record_from_folder,
)
from gaitlab.batch.resume import input_checksum, read_run_json, resume_decision, stat_key
from gaitlab.batch.task import (
    Expected,
    FrameProgress,
    SessionTask,
    TaskResult,
    clean_partials,
    run_session_task,
    with_threads,
)
from gaitlab.errors import GaitlabError, InputError, OutputError
from gaitlab.io.atomic import (
    CLAIM_SUFFIX,
    OUTPUT_MARKER,
    atomic_path,
    foreign_files,
    listed_outputs,
    note_outputs,
    read_json_record,
    write_text_atomic,
    written_by_gaitlab,
)
from gaitlab.timing import available_cores

log = logging.getLogger(__name__)

Status = Literal["done", "skipped", "failed"]
NO_PATIENT_FOLDER: Final[str] = "_no-patient-id"
LOCK_NAME: Final[str] = ".gaitlab-batch.lock"
SUMMARY_NAME: Final[str] = "batch.json"


@dataclass
class SessionOutcome:
    """What the batch did with one session.

    Attributes
    ----------
    name : str
        The session's name in the input.
    origin : str
        Where it was listed (``folder scan``, ``manifest.csv row 4``).
    input_path : str
        The bag file or folder.
    status : str
        ``done``, ``skipped`` or ``failed``.
    reason : str
        One line: why it was skipped or failed, or ``analysed``.
    key : str or None
        Its folder relative to ``OUT/sessions`` (``None`` when it never got one).
    missing_metadata : tuple of str
        Required metadata that it lacks (``patient_id``, ``session_date``).
    attempts : int
        Processes started for it (more than 1 when a worker died).
    elapsed_s : float
        Wall time of its analysis, s.
    peak_rss_mb : float
        Peak memory of the process that analysed it, MiB.
    worker : str
        ``host:pid`` of that process.
    cpu_s : float
        CPU time of its analysis (all threads), s.
    rss_after_mb : float
        Resident memory of that process after it, MiB (a Dask worker's stays flat over a batch
        unless sessions leave something behind).
    analysed : bool
        Whether its session folder exists after the batch (done, skipped, or analysed without
        gait metrics).
    """

    name: str
    origin: str
    input_path: str
    status: Status
    reason: str
    key: str | None = None
    missing_metadata: tuple[str, ...] = ()
    attempts: int = 0
    elapsed_s: float = 0.0
    peak_rss_mb: float = 0.0
    worker: str = ""
    cpu_s: float = 0.0
    rss_after_mb: float = 0.0
    analysed: bool = False


@dataclass
class BatchResult:
    """The outcome of a batch.

    Attributes
    ----------
    out : Path
        The output folder.
    outcomes : list of SessionOutcome
        One per session found, in input order.
    executor : str
        ``local (N jobs)`` or ``dask tcp://…``.
    elapsed_s : float
        Wall time of the whole batch, s.
    warnings : list of str
        Problems of the batch as a whole, e.g. workers whose gaitlab disagrees with this one.
    """

    out: Path
    outcomes: list[SessionOutcome] = field(default_factory=list)
    executor: str = ""
    elapsed_s: float = 0.0
    warnings: list[str] = field(default_factory=list)

    def with_status(self, status: Status) -> list[SessionOutcome]:
        """The outcomes of one status."""
        return [o for o in self.outcomes if o.status == status]

    @property
    def ok(self) -> bool:
        """Whether no session failed."""
        return not self.with_status("failed")

    def summary_lines(self) -> list[str]:
        """The end-of-batch summary, one line each."""
        done, skipped, failed = (self.with_status(s) for s in ("done", "skipped", "failed"))
        lines = [
            f"{len(done)} done, {len(skipped)} skipped, {len(failed)} failed "
            f"in {self.elapsed_s:.1f} s ({self.executor}); results in {self.out}"
        ]
        lines.extend(f"warning: {w}" for w in self.warnings)
        for o in skipped:
            if o.reason != "up to date":
                lines.append(f"skipped {o.name}: {o.reason}")
        for o in failed:
            lines.append(f"failed {o.name}: {o.reason}")
        for o in self.outcomes:
            if o.missing_metadata and o.analysed:
                lines.append(
                    f"missing metadata {o.name}: no {' and no '.join(o.missing_metadata)} "
                    f"(analysed, but not in any patient history)"
                )
        return lines

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (what ``batch.json`` holds)."""
        return {
            "executor": self.executor,
            "elapsed_s": self.elapsed_s,
            "counts": {s: len(self.with_status(s)) for s in ("done", "skipped", "failed")},
            "warnings": list(self.warnings),
            "sessions": [dataclasses.asdict(o) for o in self.outcomes],
        }


@dataclass
class _Planned:
    spec: SessionSpec
    outcome: SessionOutcome
    sha256: str | None = None
    folder: Path | None = None
    metadata: dict[str, Any] = field(default_factory=dict)


# --- output folder ---------------------------------------------------------------------------


BATCH_FILES: Final[frozenset[str]] = frozenset(
    {
        SUMMARY_NAME,
        "index.html",
        "sessions.csv",
        DB_NAME,
        f"{DB_NAME}-wal",
        f"{DB_NAME}-shm",
        f"{DB_NAME}-journal",
        LOCK_NAME,
    }
)
"""The files a batch writes directly in its output folder (listed in its marker from the start)."""

LOGS_FOLDER: Final[str] = "logs"
_PROBE_PREFIX: Final[str] = ".gaitlab-write-test-"
_marker_lock = threading.Lock()


def _is_temporary(name: str, /) -> bool:
    """Whether ``name`` is a temporary a killed run left or a session's lock.

    The temporaries of :mod:`gaitlab.io.atomic` (``.<name>.partial-*``, ``.<name>.old-*``) and
    :func:`~gaitlab.io.atomic.output_claim`'s ``.<name>.lock``: the batch's leftovers, not the
    user's.
    """
    return name.startswith(".") and (
        ".partial-" in name or ".old-" in name or name.endswith(CLAIM_SUFFIX)
    )


def _has_marker(out: Path, /) -> bool:
    """Whether ``out`` holds a readable gaitlab :data:`~gaitlab.io.atomic.OUTPUT_MARKER`."""
    return listed_outputs(out) is not None


def _legacy_batch_folder(out: Path, /) -> bool:
    """Whether ``out`` is a batch folder from before batches wrote a marker.

    Its ``batch.json`` is then one gaitlab wrote (:meth:`BatchResult.to_dict`).
    """
    record = read_json_record(out / SUMMARY_NAME)
    return record is not None and {"executor", "counts", "sessions"} <= record.keys()


class _Layout:
    """Which paths of a batch folder are the batch's own (see the module notes).

    A session folder ``sessions/<patient>/<session>`` is the batch's when gaitlab wrote it as a
    whole (its own marker, nothing else in it), even when the batch was killed before it listed
    it; the temporaries a killed run left are the batch's too.
    """

    def __init__(self, out: Path, /) -> None:
        self.out = out
        self._sessions: dict[str, bool] = {}

    def session_folder(self, rel: str, /) -> str | None:
        """``sessions/<patient>/<session>`` of a path inside one (``None`` for any other)."""
        parts = rel.split("/")
        if len(parts) < 4 or parts[0] not in (SESSIONS_FOLDER, FAILED_FOLDER):
            return None
        return "/".join(parts[:3])

    def leftover(self, rel: str, /) -> bool:
        """Whether ``rel`` is what a stopped batch leaves: its lock, write probe, temporaries."""
        parts = rel.split("/")
        if len(parts) == 1:
            name = parts[0]
            return name == LOCK_NAME or name.startswith(_PROBE_PREFIX) or _is_temporary(name)
        if parts[0] == LOGS_FOLDER and len(parts) == 2:
            return _is_temporary(parts[1])
        if len(parts) == 3 and parts[0] in (SESSIONS_FOLDER, FAILED_FOLDER):
            return _is_temporary(parts[2])  # a session's lock, a temporary file
        folder = self.session_folder(rel)
        return folder is not None and _is_temporary(folder.rsplit("/", 1)[1])

    def owns(self, rel: str, /) -> bool:
        if self.leftover(rel):
            return True
        parts = rel.split("/")
        if len(parts) == 1:
            return parts[0] in BATCH_FILES or parts[0] == OUTPUT_MARKER
        if parts[0] == LOGS_FOLDER and len(parts) == 2:
            return parts[1].endswith(".log")
        folder = self.session_folder(rel)
        if folder is None:
            return False
        if folder not in self._sessions:
            self._sessions[folder] = written_by_gaitlab(self.out / folder)
        return self._sessions[folder]


def _refuse_foreign(out: Path, /) -> list[str]:
    """Check that ``out`` is empty or a batch's own folder; return what to list in its marker.

    Raises
    ------
    OutputError
        When it holds files gaitlab's batch did not write (naming the folder and them).
    """
    layout = _Layout(out)
    unlisted = foreign_files(out)
    # what a batch stopped before it wrote anything leaves is no content
    content = [f for f in unlisted if not layout.leftover(f)]
    if content and not (_has_marker(out) or _legacy_batch_folder(out)):
        foreign = content
    else:
        foreign = [f for f in content if not layout.owns(f)]
    if foreign:
        shown = ", ".join(foreign[:3]) + (f", … ({len(foreign)} files)" if len(foreign) > 3 else "")
        raise OutputError(
            f"batch output {out} holds files gaitlab did not write ({shown}): a batch writes "
            f"only into an empty folder or its own; choose another folder or move them"
        )
    adopt = set()
    for rel in content:  # an earlier batch's files the marker does not list yet
        folder = layout.session_folder(rel)
        adopt.add(rel if folder is None else folder)
    return sorted(adopt)


def note_batch_outputs(out: Path, names: Sequence[str], /) -> None:
    """List ``names`` (relative to ``out``) in the batch folder's marker (thread-safe)."""
    with _marker_lock:
        note_outputs(out, names)


def prepare_output(out: Path, /) -> Path:
    """Create the output folder, prove it writable and refuse one that is not the batch's.

    An existing folder is taken only while it is empty or a batch's own: marked by gaitlab
    (:data:`~gaitlab.io.atomic.OUTPUT_MARKER`) or, from before batches marked their folder,
    holding a ``batch.json`` gaitlab wrote, and holding nothing but what its marker lists and
    the batch's outputs (module notes). The folder's marker then lists the batch's files, so
    :func:`~gaitlab.io.atomic.foreign_files` counts none of them.

    Raises
    ------
    OutputError
        When it cannot be created or written (read-only disk, no permission, no space), or
        holds files gaitlab's batch did not write (the user's: nothing is changed).
    """
    out = Path(os.path.abspath(out))
    if out.exists() and not out.is_dir():
        raise OutputError(f"batch output {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=_PROBE_PREFIX, dir=out)
        try:
            os.write(fd, b"x" * 4096)
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as err:
        raise OutputError(
            f"cannot write batch output folder {out}: {err.strerror or err}"
        ) from err
    adopt = _refuse_foreign(out)
    try:
        note_batch_outputs(out, sorted(BATCH_FILES | set(adopt)))
    except OSError as err:
        raise OutputError(
            f"cannot write batch output folder {out}: {err.strerror or err}"
        ) from err
    return out


@contextlib.contextmanager
def output_lock(out: Path, /) -> Iterator[None]:
    """Hold the batch lock of ``out`` (a second batch on the same folder is refused).

    Raises
    ------
    OutputError
        When another batch holds it.
    """
    path = Path(out) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        raise OutputError(f"cannot create lock file {path}: {err.strerror or err}") from err
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as err:
            raise OutputError(
                f"another gaitlab batch is writing {out} (lock {path} is held); wait for it"
            ) from err
        yield
    finally:
        os.close(fd)


def session_key(spec: SessionSpec, /) -> str:
    """The session's folder relative to ``OUT/sessions``: ``<patient>/<date>_<name>``."""
    md = spec.metadata
    patient = NO_PATIENT_FOLDER if md.patient_id is None else safe_name(md.patient_id)
    date = md.session_date or "undated"
    return f"{patient}/{date}_{safe_name(spec.name.replace('/', '__'), max_chars=80)}"


# --- planning -------------------------------------------------------------------------------


def _same_metadata(a: SessionSpec, b: SessionSpec) -> list[str]:
    return [n for n in METADATA_FIELDS if getattr(a.metadata, n) != getattr(b.metadata, n)]


def _outcome(spec: SessionSpec, status: Status, reason: str) -> SessionOutcome:
    return SessionOutcome(
        name=spec.name,
        origin=spec.origin,
        input_path=str(spec.path),
        status=status,
        reason=reason,
        missing_metadata=spec.metadata.missing,
    )


def _checksums(
    planned: Sequence[_Planned], *, index: HistoryIndex | None, jobs: int, rehash: bool
) -> None:
    """Fill in the input checksums, ``jobs`` inputs at a time (hashlib releases the GIL).

    With ``index``, a checksum is reused while the input's stat is unchanged (see
    :mod:`gaitlab.batch.resume`) unless ``rehash``; new checksums are cached either way. The
    cache is read and written by this thread only.
    """
    todo: list[tuple[_Planned, str | None]] = []
    for item in planned:
        if item.outcome.status != "done":
            continue
        stat = None
        if index is not None:
            try:
                stat = stat_key(item.spec.path)
            except GaitlabError as err:
                item.outcome.status, item.outcome.reason = "failed", str(err)
                continue
            item.sha256 = None if rehash else index.get_checksum(item.spec.path, stat)
            if item.sha256 is not None:
                continue
        todo.append((item, stat))

    def one(item: _Planned) -> str:
        return input_checksum(item.spec.path)

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = [pool.submit(one, item) for item, _ in todo]
        for (item, stat), future in zip(todo, futures, strict=True):
            try:
                item.sha256 = future.result()
            except GaitlabError as err:
                item.outcome.status, item.outcome.reason = "failed", str(err)
                continue
            # A file that changed while it was hashed must not be cached.
            if index is not None and stat is not None and stat_key(item.spec.path) == stat:
                index.put_checksum(item.spec.path, stat, item.sha256)


def plan_sessions(
    specs: Sequence[SessionSpec],
    out: Path,
    /,
    *,
    index: HistoryIndex | None,
    jobs: int = 1,
    strict_metadata: bool = False,
    rehash: bool = False,
) -> list[_Planned]:
    """Check, checksum, de-duplicate and place every session (no analysis yet).

    Returns the planned sessions in input order; those that will not run already carry their
    final outcome (failed or skipped with the reason).
    """
    planned = []
    for spec in specs:
        if spec.problem is not None:
            planned.append(_Planned(spec, _outcome(spec, "failed", spec.problem)))
        elif strict_metadata and spec.metadata.missing:
            missing = " and ".join(spec.metadata.missing)
            planned.append(
                _Planned(
                    spec,
                    _outcome(
                        spec,
                        "failed",
                        f"{spec.origin}: no {missing} (give it in a sidecar or the manifest; "
                        "--strict-metadata is on)",
                    ),
                )
            )
        else:
            planned.append(_Planned(spec, _outcome(spec, "done", "to analyse")))
    # The same path listed twice needs no checksum to be recognised.
    by_path: dict[str, _Planned] = {}
    for item in planned:
        if item.outcome.status == "failed":
            continue
        real = os.path.realpath(item.spec.path)
        first = by_path.get(real)
        if first is None:
            by_path[real] = item
            continue
        _mark_duplicate(item, first, what="the same session as")
    _checksums(planned, index=index, jobs=jobs, rehash=rehash)
    by_sum: dict[str, _Planned] = {}
    for item in planned:
        if item.outcome.status != "done" or item.sha256 is None:
            continue
        first = by_sum.get(item.sha256)
        if first is None:
            by_sum[item.sha256] = item
            continue
        _mark_duplicate(item, first, what="a copy (same SHA-256) of")
    # Folders: distinct sessions that would share one get the hash of their path appended.
    live = [p for p in planned if p.outcome.status == "done"]
    keys: dict[str, list[_Planned]] = {}
    for item in live:
        keys.setdefault(session_key(item.spec), []).append(item)
    sessions_root = (Path(out) / SESSIONS_FOLDER).resolve()
    for key, items in keys.items():
        for item in items:
            final = key
            if len(items) > 1:
                tag = hashlib.sha256(str(item.spec.path).encode()).hexdigest()[:6]
                final = f"{key}-{tag}"
            folder = (sessions_root / final).resolve()
            if not folder.is_relative_to(sessions_root):  # safe_name makes this impossible
                raise OutputError(f"session folder {folder} would lie outside {sessions_root}")
            item.folder = folder
            item.outcome.key = final
            item.metadata = {
                **item.spec.metadata.to_dict(),
                "batch_key": final,
                "input_path": str(item.spec.path),
            }
    return planned


def _mark_duplicate(item: _Planned, first: _Planned, *, what: str) -> None:
    differ = _same_metadata(item.spec, first.spec)
    if differ:
        item.outcome.status = "failed"
        item.outcome.reason = (
            f"{item.spec.origin}: {what} {first.spec.origin} ({first.spec.path}) "
            f"but with a different {', '.join(differ)}"
        )
    else:
        item.outcome.status = "skipped"
        item.outcome.reason = f"duplicate: {what} {first.spec.origin} ({first.spec.path})"


# --- running --------------------------------------------------------------------------------


def default_config() -> Any:
    """``gaitlab.analyze.AnalyzeConfig()``."""
    from gaitlab.analyze import AnalyzeConfig

    return AnalyzeConfig()


def _write_log(out: Path, key: str, text: str) -> str | None:
    """Write a session's traceback to ``logs/``; its path in ``out`` (None: not written)."""
    logs = out / LOGS_FOLDER
    name = f"{safe_name(key.replace('/', '__'))}.log"
    try:
        logs.mkdir(exist_ok=True)
        write_text_atomic(logs / name, text)
        note_batch_outputs(out, [f"{LOGS_FOLDER}/{name}"])
    except (OSError, OutputError):
        return None
    return f"{LOGS_FOLDER}/{name}"


def run_batch(
    source: Path,
    out: Path,
    /,
    *,
    config: Any = None,
    jobs: int = 1,
    scheduler: str | None = None,
    strict_metadata: bool = False,
    rehash: bool = False,
    progress: bool = True,
    task_fn: Callable[[SessionTask], TaskResult] = run_session_task,
) -> BatchResult:
    """Analyse every session of ``source`` into ``out``, resumably and in parallel.

    Parameters
    ----------
    source : Path
        A folder of sessions, one bag, or a manifest CSV (:func:`gaitlab.batch.discover.discover`).
    out : Path
        The batch output folder (layout in the module notes).
    config : AnalyzeConfig, optional
        Analysis configuration; ``AnalyzeConfig()`` when not given. Unless it sets
        ``threads``, each session gets ``cores // jobs`` onnxruntime threads (at least 1).
    jobs : int
        Sessions analysed at a time by local worker processes.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler: run the sessions there instead (``jobs`` is
        then ignored; the thread budget is the workers' cores per worker thread).
    strict_metadata : bool
        Fail sessions without patient id or date instead of analysing them.
    rehash : bool
        Hash every input instead of trusting the checksum cache.
    progress : bool
        Show a progress bar over sessions on stderr.
    task_fn : callable
        The per-session function (tests replace it to exercise the plumbing).

    Returns
    -------
    BatchResult
        Every session's outcome; ``result.ok`` when none failed.

    Raises
    ------
    GaitlabError
        For problems of the whole batch: unreadable input, unwritable output, another batch
        running on ``out``, missing models, an unreachable scheduler.
    """
    start = time.perf_counter()
    if jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {jobs}")
    specs = discover(Path(source), exclude=[Path(out)])  # before anything is written
    if not specs:
        raise InputError(
            f"batch input {source} holds no session (expected ROS1 .bag files, ROS2 bag "
            "folders with metadata.yaml or Smart Walker Database trial folders)"
        )
    out = prepare_output(out)
    with output_lock(out):
        if config is None:
            config = default_config()
        client = None
        if scheduler is not None:
            from gaitlab.batch.cluster import cluster_thread_budget, connect

            client = connect(scheduler)
            threads = cluster_thread_budget(client)
            executor = f"dask {scheduler}"
        else:
            threads = max(1, available_cores() // jobs)
            executor = f"local, {jobs} job{'s' if jobs > 1 else ''}"
        if getattr(config, "threads", None):  # an explicit budget wins over the automatic one
            threads = int(config.threads)
        tasks: list[SessionTask] = []
        try:
            task_config = with_threads(config, threads)
            fingerprint, model_sha = _fingerprints(task_config, task_fn)
            result = BatchResult(out, executor=executor)
            with HistoryIndex(out) as index:
                planned = plan_sessions(
                    specs,
                    out,
                    index=index,
                    jobs=jobs,
                    strict_metadata=strict_metadata,
                    rehash=rehash,
                )
                tasks = _resume(planned, index, out, fingerprint, model_sha, task_config, threads)
                _execute(
                    tasks, planned, index, out, task_fn, client=client, jobs=jobs,
                    progress=progress,
                )
                result.warnings.extend(_provenance_mismatch(planned, tasks, fingerprint, model_sha))
            for p in planned:
                p.outcome.analysed = p.folder is not None and (p.folder / layout.RUN).is_file()
            result.outcomes = [p.outcome for p in planned]
        finally:
            if client is not None:
                client.close()
            else:  # the local workers have ended (an error, Ctrl-C): what they left goes too
                for task in tasks:
                    clean_partials(Path(task.out_dir))
            _remove_empty_patient_folders(out)
        result.elapsed_s = time.perf_counter() - start
        _write_summary(out, result, language=getattr(config, "language", None))
    for line in result.summary_lines():
        log.info("%s", line)
    return result


def _remove_empty_patient_folders(out: Path, /) -> None:
    """Remove patient folders without a session (a batch stopped early), an empty ``failed/``.

    Only empty folders are removed (``rmdir`` refuses any other), never a file.
    """
    for name in (SESSIONS_FOLDER, FAILED_FOLDER):
        root = out / name
        if not root.is_dir():
            continue
        for folder in root.iterdir():
            if folder.is_dir() and not folder.is_symlink():
                with contextlib.suppress(OSError):
                    folder.rmdir()
    with contextlib.suppress(OSError):
        (out / FAILED_FOLDER).rmdir()


def _record_failure(
    out: Path, task: SessionTask, outcome: SessionOutcome, *, log_file: str | None
) -> None:
    """Write ``failed/<key>/failure.json`` beside what the failed attempt wrote (if anything).

    It names the traceback's ``log_file`` (relative to ``out``) of an unexpected error.

    A full disk can make this fail too: the failure is then only in ``batch.json`` (a warning
    says so).
    """
    folder = out / FAILED_FOLDER / task.key
    record = {
        "session": outcome.name,
        "input": task.input_path,
        "reason": outcome.reason,
        "attempts": outcome.attempts,
        "worker": outcome.worker,
        "failed_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "log": log_file,
        "partial_outputs": sorted(
            p.relative_to(folder).as_posix() for p in folder.rglob("*")
            if p.is_file() and p.name not in (OUTPUT_MARKER, FAILURE_FILE)
        ) if folder.is_dir() else [],
    }
    text = json.dumps(record, indent=2) + "\n"
    try:
        if folder.is_dir():
            write_text_atomic(folder / FAILURE_FILE, text)
        else:
            folder.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(folder, directory=True) as tmp:
                (tmp / FAILURE_FILE).write_text(text, "utf-8")
        note_batch_outputs(out, [folder.relative_to(out).as_posix()])
    except (OSError, OutputError) as err:
        log.warning("failure of session %s not recorded in %s: %s", outcome.name, folder, err)


def _forget_failure(out: Path, key: str, /) -> None:
    """Remove an earlier failure's ``failed/<key>`` once the session is done (gaitlab's own)."""
    folder = out / FAILED_FOLDER / key
    if written_by_gaitlab(folder):
        shutil.rmtree(folder, ignore_errors=True)


def _fingerprints(config: Any, task_fn: Callable[..., Any]) -> tuple[str, list[str]]:
    fingerprint = config.fingerprint() if hasattr(config, "fingerprint") else repr(config)
    if task_fn is run_session_task:
        from gaitlab.analyze import model_hashes

        return fingerprint, list(model_hashes(config))
    hashes = getattr(config, "model_sha256", [])
    return fingerprint, list(hashes)


def _resume(
    planned: Sequence[_Planned],
    index: HistoryIndex,
    out: Path,
    fingerprint: str,
    model_sha: Sequence[str],
    config: Any,
    threads: int,
) -> list[SessionTask]:
    tasks = []
    indexed = index.keys()
    for item in planned:
        if item.outcome.status != "done":
            continue
        assert item.folder is not None and item.sha256 is not None
        decision = resume_decision(
            item.folder,
            input_sha256=item.sha256,
            config_fingerprint=fingerprint,
            model_sha256=model_sha,
            metadata=item.metadata,
        )
        if not decision.run:
            error = _metrics_error(item.folder)
            if error is not None:
                # Same input, configuration and models: analysing again would fail the same way.
                item.outcome.status = "failed"
                item.outcome.reason = f"no gait metrics (unchanged, not redone): {error}"
                continue
            item.outcome.status, item.outcome.reason = "skipped", decision.reason
            clean_partials(item.folder)  # what a killed batch's attempts left, unless running
            if item.outcome.key not in indexed:
                _index_folder(index, out, item)
            continue
        log.info("session %s: %s", item.spec.name, decision.reason)
        item.outcome.reason = decision.reason
        item.folder.parent.mkdir(parents=True, exist_ok=True)
        clean_partials(item.folder)
        assert item.outcome.key is not None
        tasks.append(
            SessionTask(
                key=item.outcome.key,
                input_path=str(item.spec.path),
                out_dir=str(item.folder),
                config=config,
                metadata=item.metadata,
                threads=threads,
                failed_dir=str(out / FAILED_FOLDER / item.outcome.key),
                expected=Expected(item.sha256, fingerprint, tuple(model_sha)),
            )
        )
    return tasks


def _provenance_mismatch(
    planned: Sequence[_Planned],
    tasks: Sequence[SessionTask],
    fingerprint: str,
    model_sha: Sequence[str],
) -> list[str]:
    """Sessions whose worker recorded another fingerprint or models than this process expects.

    It happens when the workers run a different gaitlab (a Dask worker with another version,
    or code changed while the batch ran): resume could then never skip those sessions.
    """
    ran = {t.key for t in tasks}
    odd = []
    for item in planned:
        if item.outcome.key not in ran or item.folder is None:
            continue
        run = read_run_json(item.folder)
        if run is None or (item.outcome.status == "failed" and not _metrics_error(item.folder)):
            continue
        if run.config_fingerprint != fingerprint or run.model_sha256s != sorted(model_sha):
            odd.append(item.spec.name)
    if not odd:
        return []
    return [
        f"{len(odd)} session(s) ({', '.join(odd[:3])}{' …' if len(odd) > 3 else ''}) were "
        "analysed with another configuration fingerprint or models than this process computes: "
        "the workers run a different gaitlab (or it changed during the batch); resume will redo "
        "them until both agree"
    ]


def _metrics_error(folder: Path) -> str | None:
    """The ``metrics_error`` a session folder's ``run.json`` records (``None``: metrics fine)."""
    run = read_run_json(folder)
    error = None if run is None else run.metrics_error
    return str(error).splitlines()[0] if error else None


def _note_session_folder(out: Path, folder: Path, /) -> None:
    """List a session folder the batch wrote in the output folder's marker."""
    try:
        note_batch_outputs(out, [folder.relative_to(out).as_posix()])
    except (OSError, OutputError) as err:  # the next run adopts it (prepare_output)
        log.warning("session folder %s not listed in %s: %s", folder, OUTPUT_MARKER, err)


def _index_folder(index: HistoryIndex, out: Path, item: _Planned) -> None:
    assert item.folder is not None
    try:
        index.upsert(record_from_folder(out, item.folder))
    except GaitlabError as err:
        log.warning("session %s analysed but not indexed: %s", item.spec.name, err)


def _execute(
    tasks: Sequence[SessionTask],
    planned: Sequence[_Planned],
    index: HistoryIndex,
    out: Path,
    task_fn: Callable[[SessionTask], TaskResult],
    *,
    client: Any,
    jobs: int,
    progress: bool,
) -> None:
    by_key = {p.outcome.key: p for p in planned if p.outcome.key is not None}
    by_task = {t.key: t for t in tasks}
    if not tasks:
        return
    import sys

    from gaitlab.progress import Progress

    # With one local job the worker draws analyze's bar over frame sets, and the parent names
    # each session as it starts; with several, or on Dask, the parent draws one bar over
    # sessions, followed by how far each running session is (the workers report their frame
    # sets: FrameProgress).
    frame_bars = progress and client is None and jobs == 1
    bar = Progress(
        len(tasks), label="sessions", unit="sessions", enabled=progress and not frame_bars
    )
    frames = _FrameNotes(bar, {k: p.spec.name for k, p in by_key.items() if k is not None})
    started = 0

    def on_start(task: SessionTask, attempt: int) -> None:
        nonlocal started
        item = by_key[task.key]
        item.outcome.attempts = attempt
        if frame_bars:
            started += attempt == 1
            again = f" (attempt {attempt})" if attempt > 1 else ""
            sys.stderr.write(f"session {started}/{len(tasks)}: {item.spec.name}{again}\n")

    def on_result(res: TaskResult) -> None:
        item = by_key[res.key]
        o = item.outcome
        o.attempts = max(o.attempts, 1)
        o.elapsed_s, o.peak_rss_mb, o.worker = res.elapsed_s, res.peak_rss_mb, res.worker
        o.cpu_s, o.rss_after_mb = res.cpu_s, res.rss_after_mb
        error = _metrics_error(item.folder) if res.ok and item.folder is not None else None
        if res.ok and error is not None:
            o.status, o.reason = "failed", f"no gait metrics: {error}"
        elif res.ok:
            o.status, o.reason = "done", res.reason or "analysed"
            _index_folder(index, out, item)
            _forget_failure(out, res.key)
        else:
            o.status, o.reason = "failed", res.reason or "failed"
            log_file = _write_log(out, res.key, res.detail) if res.detail else None
            _record_failure(out, by_task[res.key], o, log_file=log_file)
        if o.status == "failed":
            line = f"failed: {item.spec.name}: {o.reason}"
            if bar.enabled:
                bar.print(line)
            else:
                log.warning("%s", line)
        if res.ok and item.folder is not None and item.folder.is_dir():
            _note_session_folder(out, item.folder)
        frames.finished(res.key)
        bar.update(1)

    if frame_bars:
        tasks = [dataclasses.replace(t, progress=True) for t in tasks]
    elif progress:
        topic = f"gaitlab-frames-{os.getpid()}-{time.time_ns()}" if client is not None else None
        tasks = [
            dataclasses.replace(t, report_frames=True, progress_topic=topic) for t in tasks
        ]
    with bar:
        if client is not None:
            from gaitlab.batch.cluster import run_dask

            run_dask(
                task_fn, tasks, client=client, on_result=on_result,
                on_progress=frames.update if progress else None,
                progress_topic=tasks[0].progress_topic,
            )
        else:
            from gaitlab.batch.pool import run_local

            run_local(
                task_fn, tasks, jobs=jobs, on_result=on_result, on_start=on_start,
                on_progress=frames.update if progress else None,
            )
    # What killed attempts left behind (their retries wrote the session atomically), and the
    # sessions' locks (kept while an orphaned attempt of an earlier batch holds one).
    for task in tasks:
        clean_partials(Path(task.out_dir))


class _FrameNotes:
    """The frame sets each running session has reached, shown after the batch's bar.

    Updated from the workers' :class:`~gaitlab.batch.task.FrameProgress` (on Dask from the
    client's event loop thread, hence the lock).
    """

    MAX_SHOWN = 3

    def __init__(self, bar: Any, names: dict[str, str]) -> None:
        self.bar = bar
        self.names = names
        self.running: dict[str, FrameProgress] = {}
        self.frames_done = 0  # of the sessions that ended
        self._lock = threading.Lock()

    def update(self, message: FrameProgress) -> None:
        """A worker's report."""
        with self._lock:
            self.running[message.key] = message
            self._show()

    def finished(self, key: str) -> None:
        """The session ended (its result came)."""
        with self._lock:
            ended = self.running.pop(key, None)
            if ended is not None:
                self.frames_done += ended.done
                self._show()

    def _show(self) -> None:
        parts = []
        for key, m in list(self.running.items())[: self.MAX_SHOWN]:
            name = self.names.get(key, key)
            parts.append(f"{name} {m.done}/{m.total}" if m.total else f"{name} {m.done}")
        more = len(self.running) - self.MAX_SHOWN
        if more > 0:
            parts.append(f"+{more} more")
        total = self.frames_done + sum(m.done for m in self.running.values())
        running = f"; {', '.join(parts)}" if parts else ""
        self.bar.set_note(f"frame sets: {total} done{running}" if total or parts else "")


def _write_summary(out: Path, result: BatchResult, /, *, language: str | None) -> None:
    """:func:`write_batch_outputs`, or a warning in the result when the disk cannot take them.

    The sessions are finished and indexed by then; the previous summary files stay as they
    were (each is written atomically) and the next batch writes them again.
    """
    try:
        write_batch_outputs(out, result, language=language)
    except (OSError, OutputError) as err:
        why = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        result.warnings.append(
            f"batch summary in {out} not updated ({SUMMARY_NAME}, index.html, sessions.csv): {why}"
        )


def write_batch_outputs(out: Path, result: BatchResult, /, *, language: str | None = None) -> None:
    """Write ``batch.json``, ``index.html`` and ``sessions.csv`` of ``out`` (atomically).

    ``index.html`` is in ``language`` (``en``, ``pt``, ``es``; default the environment's
    locale); ``batch.json`` and ``sessions.csv`` keep their English keys and column names.
    """
    from gaitlab.batch.export import write_sessions_csv
    from gaitlab.batch.index_html import write_index_html

    write_text_atomic(
        out / SUMMARY_NAME, json.dumps(result.to_dict(), indent=2, sort_keys=True) + "\n"
    )
    with HistoryIndex(out) as index:
        records = index.sessions()
    write_sessions_csv(out / "sessions.csv", records)
    write_index_html(out / "index.html", records, result=result, language=language)
