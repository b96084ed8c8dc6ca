"""Atomic outputs that replace only what gaitlab wrote.

An interrupted run (a crash, a kill, a full disk) therefore never leaves a half-written file
or folder where a good one stood: either the old result is intact or the new one is complete.
A finished output gets the permissions the user's umask gives any new file (the temporary
names are private while they are written).

``--overwrite`` never deletes what gaitlab did not write. Every folder gaitlab writes as a whole
carries :data:`OUTPUT_MARKER`, a JSON file listing the files it wrote there (files gaitlab
writes into a marked folder later, a report or a video, are added to the list). An existing
folder is replaced only while it is empty or everything in it is on its marker's list, and no
output may be, hold or lie inside one of the run's inputs.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import shutil
import tempfile
import threading
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.errors import GaitlabError, OutputError

OUTPUT_MARKER = ".gaitlab-output.json"
"""The file in each folder gaitlab wrote that lists what it wrote there (relative paths)."""

_MARKER_FORMAT = "gaitlab-output"


def check_output_path(
    path: Path | str,
    /,
    *,
    overwrite: bool,
    what: str = "output",
    file: bool = False,
    folder: bool = False,
    inputs: Iterable[Path | str] = (),
) -> None:
    """Refuse an output that would destroy something gaitlab did not write.

    Refused: an existing output without ``overwrite`` (an empty folder is no loss and is
    taken); an output that is, holds or lies inside
    one of ``inputs``; with ``file``, a folder at ``path`` (the atomic write would replace the
    folder and everything in it by the one file); with ``folder`` (a folder output), a file at
    ``path``, with or without ``overwrite`` (never replaced by a folder); with ``overwrite``, an
    existing folder that holds anything gaitlab did not write (see the module docstring); an
    unwritable parent folder.

    Raises
    ------
    OutputError
        With a one-line message naming the path.
    """
    path = Path(path)
    _refuse_inputs(path, inputs, what=what)
    if file and path.is_dir():
        raise OutputError(f"{what} {path} is a folder: give a file name")
    if folder and (path.is_file() or (path.is_symlink() and not path.is_dir())):
        raise OutputError(f"{what} {path} is a file, not a folder: give a folder name")
    if path.is_dir() and not path.is_symlink() and not any(path.iterdir()):
        pass  # an empty folder holds nothing to lose
    elif path.exists() or path.is_symlink():
        if not overwrite:
            raise OutputError(f"{what} {path} exists (pass --overwrite to replace it)")
        if path.is_dir() and not path.is_symlink():
            foreign = foreign_files(path)
            if foreign:
                shown = ", ".join(foreign[:3]) + (", …" if len(foreign) > 3 else "")
                raise OutputError(
                    f"{what} {path} holds files gaitlab did not write ({shown}): --overwrite "
                    f"replaces only a folder gaitlab wrote; choose another folder or move them"
                )
    parent = path.parent if str(path.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"cannot create folder {parent} for {what} {path}: it is a file")
    if not parent.exists():
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputError(
                f"cannot create folder {parent} for {what} {path}: {err.strerror}"
            ) from err
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {what} {path}: folder {parent} is not writable")


def _refuse_inputs(path: Path, inputs: Iterable[Path | str], /, *, what: str) -> None:
    """An output must not be an input, hold one (a folder) or lie inside one (a bag folder)."""
    target = path.resolve()
    for given in inputs:
        source = Path(given).resolve()
        if target == source:
            raise OutputError(f"{what} {path} is the input {given}: choose another output")
        if source.is_relative_to(target):
            raise OutputError(
                f"{what} {path} holds the input {given}: choose an output folder apart from it"
            )
        if target.is_relative_to(source):
            raise OutputError(f"{what} {path} lies inside the input {given}: choose another")


def read_json_record(path: Path, /) -> dict[str, object] | None:
    """A JSON object read from a plain file; None for a link, no file, unreadable or not an object.

    For the records gaitlab looks for in folders it may replace (markers, batch summaries): a
    file that is not one of them is never an error there, only not gaitlab's.
    """
    if path.is_symlink() or not path.is_file():
        return None
    try:
        record = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def read_json_object(
    path: Path | str, /, *, error: type[GaitlabError] | None = None
) -> dict[str, Any]:
    """A JSON object the user's input must hold (a record read as input, not looked for).

    Raises
    ------
    error
        (:class:`InputError` unless given) The file unreadable, not JSON, or not an object: one
        line naming it.
    """
    from gaitlab.errors import InputError

    fail = error or InputError
    path = Path(path)
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as err:  # not UTF-8, or not JSON
        raise fail(f"cannot read {path}: not valid JSON ({err})") from err
    except OSError as err:
        raise fail(f"cannot read {path}: {err}") from err
    if not isinstance(value, dict):
        raise fail(f"{path} must hold a JSON object")
    return value


def listed_outputs(folder: Path, /) -> set[str] | None:
    """The relative paths a folder's marker lists; None without a readable gaitlab marker."""
    record = read_json_record(folder / OUTPUT_MARKER)
    if record is None or record.get("format") != _MARKER_FORMAT:
        return None
    files = record.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return set(files)


def foreign_files(folder: Path | str, /) -> list[str]:
    """Files (relative paths, sorted) in ``folder`` that its marker does not list.

    A listed subfolder with a marker of its own is checked by that marker; a folder without a
    readable marker has every file foreign. Links count as files (replacing the folder removes
    the link, not what it points to). An empty folder has none.
    """
    folder = Path(folder)
    listed = listed_outputs(folder)
    foreign: list[str] = []
    for root, dirs, names in os.walk(folder):
        here = Path(root)
        rel_root = here.relative_to(folder)
        for d in list(dirs):
            sub = here / d
            rel = (rel_root / d).as_posix()
            if sub.is_symlink():
                dirs.remove(d)
                names.append(d)
            elif listed is not None and rel in listed and listed_outputs(sub) is not None:
                dirs.remove(d)
                foreign += [f"{rel}/{f}" for f in foreign_files(sub)]
        for name in names:
            rel = (rel_root / name).as_posix()
            if rel == OUTPUT_MARKER or (listed is not None and rel in listed):
                continue
            foreign.append(rel)
    return sorted(foreign)


def written_by_gaitlab(folder: Path | str, /) -> bool:
    """Whether ``folder`` is a folder gaitlab wrote, holding nothing else since."""
    folder = Path(folder)
    return folder.is_dir() and listed_outputs(folder) is not None and not foreign_files(folder)


def owned_outputs(folder: Path | str, /) -> set[str]:
    """The names directly in ``folder`` that gaitlab wrote there (its marker's list).

    A name counts only while it is a real file or folder (not a link the user put in its place).
    """
    folder = Path(folder)
    listed = listed_outputs(folder) or set()
    top = {name.split("/", 1)[0] for name in listed}
    return {n for n in top if (folder / n).exists() and not (folder / n).is_symlink()}


def note_outputs(folder: Path | str, names: Iterable[str], /) -> None:
    """Add ``names`` (relative to ``folder``) to its marker, creating the marker if needed."""
    folder = Path(folder)
    listed = listed_outputs(folder) or set()
    new = listed | {Path(n).as_posix() for n in names}
    if new != listed or not (folder / OUTPUT_MARKER).is_file():
        _write_marker(folder, new)


def _write_marker(folder: Path, files: set[str], /) -> None:
    from gaitlab import __version__

    record = {"format": _MARKER_FORMAT, "gaitlab_version": __version__, "files": sorted(files)}
    write_text_atomic(folder / OUTPUT_MARKER, json.dumps(record, indent=1) + "\n")


def _mark_new_folder(folder: Path, /) -> None:
    """Write the marker of a folder gaitlab has just filled: everything in it is its own."""
    files = {
        (Path(root) / name).relative_to(folder).as_posix()
        for root, _dirs, names in os.walk(folder)
        for name in names
    }
    files.discard(OUTPUT_MARKER)
    _write_marker(folder, files)


def current_umask() -> int:
    """The process's file-mode creation mask, read without changing it where the OS allows.

    Linux reports it in ``/proc/self/status``; elsewhere it is read by setting and restoring it
    (which, for an instant, affects files created by other threads).
    """
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def _publish_mode(tmp: Path) -> None:
    """Give a finished temporary file or folder the mode the umask allows.

    ``mkstemp`` and ``mkdtemp`` create 0600 / 0700; anything created inside a temporary folder
    by ordinary means already has the umask's mode and is left as it is.
    """
    mode = (0o777 if tmp.is_dir() else 0o666) & ~current_umask()
    tmp.chmod(mode)


def _temporary_sibling(path: Path, *, directory: bool) -> Path:
    parent = path.parent if str(path.parent) else Path(".")
    prefix = f".{path.name}.partial-"
    try:
        if directory:
            return Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
        fd, name = tempfile.mkstemp(prefix=prefix, suffix=path.suffix, dir=parent)
        os.close(fd)
        return Path(name)
    except OSError as err:
        raise OutputError(f"cannot write {path}: {err.strerror}") from err


def _replace(tmp: Path, path: Path) -> None:
    """Move ``tmp`` onto ``path``; an existing folder is swapped out, then removed.

    The folder is checked again here, not only before the run began: a file the user put in it
    meanwhile is theirs and stops the replacement.
    """
    if path.is_dir() and not path.is_symlink():
        foreign = foreign_files(path)
        if foreign:
            raise OutputError(
                f"{path} now holds files gaitlab did not write ({foreign[0]}, …): "
                f"not replaced; the new result is not kept"
            )
        # a unique name: one left by a killed run must not stop this one
        old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
        try:
            os.replace(path, old)
        except OSError as err:
            shutil.rmtree(old, ignore_errors=True)
            raise OutputError(f"cannot replace {path}: {err.strerror or err}") from err
        try:
            os.replace(tmp, path)
        except OSError as err:
            os.replace(old, path)
            raise OutputError(f"cannot replace {path}: {err.strerror or err}") from err
        shutil.rmtree(old, ignore_errors=True)
    else:
        if tmp.is_dir() and (path.exists() or path.is_symlink()):
            raise OutputError(f"{path} is a file, not a folder: not replaced by one")
        try:
            os.replace(tmp, path)
        except OSError as err:
            raise OutputError(f"cannot write {path}: {err.strerror or err}") from err


@contextlib.contextmanager
def atomic_path(
    path: Path | str, /, *, directory: bool = False, failed_to: Path | str | None = None
) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it to ``path``.

    Parameters
    ----------
    path : Path
        Final location (file or folder).
    directory : bool
        Yield an empty temporary folder instead of a file name.
    failed_to : Path, optional
        With ``directory``: where the temporary folder goes when the block fails (what was
        written before the error, for whoever looks into the failure), replacing a folder
        gaitlab wrote there; it is removed as usual when it cannot be moved there.

    Notes
    -----
    On any exception the temporary file or folder is removed (or moved to ``failed_to``) and
    ``path`` is left as it was.
    On success the file or folder gets the mode the umask allows (0644 / 0755 under the usual
    umask 022), not the private mode of its temporary name. A folder gets its
    :data:`OUTPUT_MARKER` listing everything in it; an output written into a marked folder is
    added to that folder's list.
    """
    path = Path(path)
    tmp = _temporary_sibling(path, directory=directory)
    try:
        yield tmp
        if directory and tmp.is_dir():
            _mark_new_folder(tmp)
        _publish_mode(tmp)
        _replace(tmp, path)
        parent = path.parent if str(path.parent) else Path(".")
        if path.name != OUTPUT_MARKER and listed_outputs(parent) is not None:
            note_outputs(parent, [path.name])
    except BaseException:
        if tmp.is_dir():
            if failed_to is None or not _set_aside(tmp, Path(failed_to)):
                shutil.rmtree(tmp, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise


def _set_aside(tmp: Path, failed_to: Path, /) -> bool:
    """Move a failed run's temporary folder to ``failed_to``; whether it could be.

    An earlier failure's folder there is replaced only when gaitlab wrote it; nothing is
    raised (the run's own error is the one to report).
    """
    try:
        _mark_new_folder(tmp)
        _publish_mode(tmp)
        failed_to.parent.mkdir(parents=True, exist_ok=True)
        if failed_to.exists() or failed_to.is_symlink():
            if not written_by_gaitlab(failed_to):
                return False
            shutil.rmtree(failed_to)
        os.replace(tmp, failed_to)
    except OSError:
        return False
    return True


def json_ready(value: Any, /) -> Any:
    """``value`` as JSON can hold it: the one conversion of every record gaitlab writes.

    Numpy scalars and arrays as Python's, a non-finite number as null (so ``allow_nan=False``
    holds), mapping keys as strings (run.json, summary.json, agreement.json).
    """
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_text_atomic(path: Path | str, text: str, /) -> None:
    """Write a text file atomically (UTF-8)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


# --- one writer per output ---------------------------------------------------------------

CLAIM_SUFFIX = ".lock"
"""The suffix of an output's claim file, ``.<name>.lock`` beside it."""

_CLAIM_POLL_S = 0.25
_held_claims: dict[Path, int] = {}
_held_lock = threading.Lock()


def claim_path(path: Path | str, /) -> Path:
    """The claim file of an output: ``.<name>.lock`` beside it."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    return parent / f".{path.name}{CLAIM_SUFFIX}"


@contextlib.contextmanager
def output_claim(path: Path | str, /, *, wait: bool) -> Iterator[bool]:
    """Be the one writer of an output while the block runs (``flock`` on :func:`claim_path`).

    Two processes writing one output folder would each replace the other's result; the
    second to come waits (``wait``) or is told at once (the block gets ``False``). Within one
    process the claim is re-entrant: the batch's attempt claims its session folder, and
    ``analyze_session`` under it claims it again, by whatever path (links are resolved). The
    holder removes the claim file it created when it lets go (a file of that name that was
    there before and is not gaitlab's stays); one left by a killed process is taken over
    (``flock`` ends with its holder) and removed.
    ``flock`` is not reliable on every network filesystem: a shared folder written from
    several hosts should be one where it is (NFSv4, CephFS, Lustre with ``flock``).

    Yields
    ------
    bool
        Whether the claim is held.

    Raises
    ------
    OSError
        When the claim file cannot be created (a read-only or full folder).
    """
    # one key for one folder however it is named (relative, through a symbolic link)
    given = claim_path(path)
    lock = Path(os.path.realpath(given.parent)) / given.name
    with _held_lock:
        if lock in _held_claims:
            _held_claims[lock] += 1
            mine = True
        else:
            mine = False
    if mine:
        try:
            yield True
        finally:
            with _held_lock:
                _held_claims[lock] -= 1
        return
    with _flock(lock, wait=wait) as held:
        if held:
            with _held_lock:
                _held_claims[lock] = 1
        try:
            yield held
        finally:
            if held:
                with _held_lock:
                    del _held_claims[lock]


_CLAIM_SIGNATURE = "gaitlab output claim\n"
"""What a claim file gaitlab created holds: only such a file is ever removed."""


@contextlib.contextmanager
def _flock(lock: Path, /, *, wait: bool) -> Iterator[bool]:
    while True:
        created = not lock.exists()
        with lock.open("a") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                if not wait:
                    yield False
                    return
                time.sleep(_CLAIM_POLL_S)
                continue
            try:
                if not _same_file(handle, lock):
                    continue  # removed by its holder while this one waited: again
                if created and os.fstat(handle.fileno()).st_size == 0:
                    handle.write(_CLAIM_SIGNATURE)
                    handle.flush()
                try:
                    yield True
                finally:
                    _remove_claim_file(lock)  # a waiter sees it gone and takes a new one
                return
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)


def _remove_claim_file(lock: Path, /) -> None:
    """Remove a claim file gaitlab created (signed); someone else's file of that name stays."""
    with contextlib.suppress(OSError):
        if lock.read_text("utf-8", errors="replace") == _CLAIM_SIGNATURE:
            lock.unlink()


def _same_file(handle: Any, path: Path, /) -> bool:
    try:
        return os.fstat(handle.fileno()).st_ino == path.stat().st_ino
    except FileNotFoundError:
        return False
