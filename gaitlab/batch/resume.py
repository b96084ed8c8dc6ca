"""Resume: decide whether a session's previous result can be kept.

A session is skipped when its folder holds every output of ``analyze`` and its ``run.json``
records the same input checksum, configuration fingerprint, model hashes and session metadata
as the run about to start; anything else is redone. ``analyze`` writes the session folder
atomically, so an interrupted batch leaves either a complete previous result or none.

The input checksum is the SHA-256 of the bag file, or for a folder session (ROS2 bag, Smart
Walker Database trial) of its files' relative paths and contents (:func:`input_checksum`, the
same definition as ``run.json["input_sha256"]``). Files are streamed (bags are gigabytes).
Because hashing a year of recordings takes minutes, a checksum may be reused from a cache
while the input's size, modification time and inode are unchanged (as ``make``, ``rsync`` and
``git`` decide); ``gaitlab batch --rehash`` always hashes.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Protocol

from gaitlab import layout
from gaitlab.batch.discover import METADATA_FIELDS
from gaitlab.errors import InputError
from gaitlab.run_record import RunRecord

BASE_OUTPUTS: Final[tuple[str, ...]] = (
    layout.TRAJECTORIES, layout.RAW_TRAJECTORIES, layout.KEYPOINTS_2D, layout.RUN,
)
"""Files of every analysed session folder (docs/contracts.md, "Session folder")."""
METRICS_OUTPUTS: Final[tuple[str, ...]] = layout.METRICS_FILES
"""Files written when the gait metrics could be computed (``run.json["metrics_error"]`` null)."""
SESSION_OUTPUTS: Final[tuple[str, ...]] = (
    *BASE_OUTPUTS,
    *METRICS_OUTPUTS,
    layout.REPORT_HTML,
    layout.REPORT_PDF,
)
"""Every file of a complete session folder analysed with the default configuration."""


CHUNK_BYTES: Final[int] = 1 << 20


def _files_below(folder: Path) -> Iterator[tuple[str, Path]]:
    for here, dirs, files in os.walk(folder):
        dirs.sort()
        for name in sorted(files):
            path = Path(here) / name
            yield path.relative_to(folder).as_posix(), path


def _update_with_file(digest: Any, path: Path, buffer: bytearray) -> None:
    view = memoryview(buffer)
    with path.open("rb", buffering=0) as f:
        while n := f.readinto(view):
            digest.update(view[:n])


def input_checksum(path: Path, /) -> str:
    """SHA-256 (hex) of a session's input, as ``analyze`` records it in ``run.json``.

    A file: the SHA-256 of its bytes. A folder: one SHA-256 over its files in sorted path
    order, each as its relative path, a NUL byte, then its bytes (the definition of
    ``gaitlab.analyze``'s ``input_sha256``, so that the two can be compared). Files are
    streamed in 1 MiB chunks.

    Raises
    ------
    InputError
        When the input cannot be read.
    """
    path = Path(path)
    buffer = bytearray(CHUNK_BYTES)
    digest = hashlib.sha256()
    try:
        if path.is_file():
            _update_with_file(digest, path, buffer)
            return digest.hexdigest()
        if path.is_dir():
            for file in sorted(p for p in path.rglob("*") if p.is_file()):
                digest.update(str(file.relative_to(path)).encode() + b"\0")
                _update_with_file(digest, file, buffer)
            return digest.hexdigest()
    except OSError as err:
        raise InputError(f"cannot read session input {path}: {err.strerror or err}") from err
    raise InputError(f"session input {path} does not exist")


def stat_key(path: Path, /) -> str:
    """What a cached checksum is valid for: sizes, modification times and inodes of the input.

    Raises
    ------
    InputError
        When the input cannot be read.
    """
    path = Path(path)
    try:
        if path.is_file():
            st = path.stat()
            return f"file:{st.st_size}:{st.st_mtime_ns}:{st.st_ino}"
        listing = hashlib.sha256()
        for rel, file in sorted(_files_below(path)):
            st = file.stat()
            listing.update(f"{rel}\0{st.st_size}\0{st.st_mtime_ns}\0{st.st_ino}\n".encode())
        return f"dir:{listing.hexdigest()}"
    except OSError as err:
        raise InputError(f"cannot read session input {path}: {err.strerror or err}") from err


class ChecksumCache(Protocol):
    """Where checksums are remembered between batches (the history database)."""

    def get_checksum(self, path: Path, stat: str, /) -> str | None:
        """The cached checksum of ``path`` if it was computed for the same ``stat``."""

    def put_checksum(self, path: Path, stat: str, sha256: str, /) -> None:
        """Remember a checksum."""


def cached_checksum(path: Path, /, *, cache: ChecksumCache | None) -> tuple[str, bool]:
    """The input checksum of ``path``, from ``cache`` when still valid.

    Returns
    -------
    sha256 : str
    from_cache : bool
    """
    if cache is None:
        return input_checksum(path), False
    key = stat_key(path)
    hit = cache.get_checksum(path, key)
    if hit is not None:
        return hit, True
    digest = input_checksum(path)
    # The stat is taken again: a file changed while it was hashed must not be cached.
    if stat_key(path) == key:
        cache.put_checksum(path, key, digest)
    return digest, False


@dataclass(frozen=True)
class ResumeDecision:
    """Whether to (re)analyse a session, and why.

    Attributes
    ----------
    run : bool
        ``False`` when the previous result is complete and up to date.
    reason : str
        One line: ``no previous result``, ``outputs incomplete (missing report.pdf)``,
        ``input changed``, ``configuration changed``, ``models changed``,
        ``metadata changed``, ``up to date``.
    """

    run: bool
    reason: str


def read_run_json(session_dir: Path, /) -> RunRecord | None:
    """The ``run.json`` of a session folder, or ``None`` when absent or unreadable."""
    return RunRecord.try_read(session_dir)


def expected_outputs(run: RunRecord | Mapping[str, Any], /) -> list[str]:
    """The files a session folder must hold, given what its ``run.json`` says was done.

    The base tables always; the metrics tables unless ``metrics_error`` is set; one report per
    ``config.report_formats`` (both by default) when the metrics were computed.
    """
    record = RunRecord.of(run)
    names = list(BASE_OUTPUTS)
    if record.metrics_error:
        return names
    names.extend(METRICS_OUTPUTS)
    formats = record.config.get("report_formats", ("html", "pdf"))
    names.extend(f"report.{fmt}" for fmt in formats if fmt in ("html", "pdf"))
    return names


def resume_decision(
    session_dir: Path,
    /,
    *,
    input_sha256: str,
    config_fingerprint: str,
    model_sha256: Sequence[str],
    metadata: Mapping[str, Any],
) -> ResumeDecision:
    """Decide whether a session must be (re)analysed.

    Parameters
    ----------
    session_dir : Path
        The session's output folder.
    input_sha256 : str
        Checksum of the input now (:func:`input_checksum`).
    config_fingerprint : str
        ``AnalyzeConfig.fingerprint()`` of the run about to start.
    model_sha256 : sequence of str
        ``gaitlab.analyze.model_hashes(config)``.
    metadata : mapping
        The session metadata about to be passed to analyze (its
        :data:`~gaitlab.batch.discover.METADATA_FIELDS` are compared with ``run.json``).

    Returns
    -------
    ResumeDecision
    """
    session_dir = Path(session_dir)
    if not session_dir.is_dir():
        return ResumeDecision(True, "no previous result")
    run = read_run_json(session_dir)
    if run is None:
        return ResumeDecision(True, "previous result has no readable run.json")
    missing = [
        name
        for name in expected_outputs(run)
        if not (session_dir / name).is_file() or (session_dir / name).stat().st_size == 0
    ]
    if missing:
        return ResumeDecision(True, f"outputs incomplete (missing {', '.join(missing)})")
    if run.input_sha256 != input_sha256:
        return ResumeDecision(True, "input changed")
    if run.config_fingerprint != config_fingerprint:
        return ResumeDecision(True, "configuration changed")
    if run.model_sha256s != sorted(model_sha256):
        return ResumeDecision(True, "models changed")
    recorded = run.section("session")
    changed = [n for n in METADATA_FIELDS if recorded.get(n) != metadata.get(n)]
    if changed:
        return ResumeDecision(True, f"metadata changed ({', '.join(changed)})")
    return ResumeDecision(False, "up to date")
