"""Atomic outputs: write to a temporary name beside the target, then rename.

An interrupted run (a crash, a kill, a full disk) therefore never leaves a half-written file
or folder where a good one stood: either the old result is intact or the new one is complete.
A finished output gets the permissions the user's umask gives any new file (the temporary
names are private while they are written).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from gaitlab.errors import OutputError


def check_output_path(
    path: Path, /, *, overwrite: bool, what: str = "output", file: bool = False
) -> None:
    """Refuse an existing output without ``overwrite`` and an unwritable parent folder.

    With ``file``, also refuse a folder at ``path`` even with ``overwrite``: the atomic write
    would replace the whole folder, and everything in it, with the one file.

    Raises
    ------
    OutputError
        With a one-line message naming the path.
    """
    path = Path(path)
    if file and path.is_dir():
        raise OutputError(f"{what} {path} is a folder: give a file name")
    if path.exists() and not overwrite:
        raise OutputError(f"{what} {path} exists (pass --overwrite to replace it)")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise OutputError(
                f"cannot create folder {parent} for {what} {path}: {err.strerror}"
            ) from err
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {what} {path}: folder {parent} is not writable")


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
    """Move ``tmp`` onto ``path``; an existing folder is swapped out, then removed."""
    if path.is_dir() and not path.is_symlink():
        old = path.with_name(f".{path.name}.old-{os.getpid()}")
        os.replace(path, old)
        try:
            os.replace(tmp, path)
        except OSError:
            os.replace(old, path)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        if path.exists() and tmp.is_dir():
            path.unlink()
        os.replace(tmp, path)


@contextlib.contextmanager
def atomic_path(path: Path | str, /, *, directory: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it to ``path``.

    Parameters
    ----------
    path : Path
        Final location (file or folder).
    directory : bool
        Yield an empty temporary folder instead of a file name.

    Notes
    -----
    On any exception the temporary file or folder is removed and ``path`` is left as it was.
    On success the file or folder gets the mode the umask allows (0644 / 0755 under the usual
    umask 022), not the private mode of its temporary name.
    """
    path = Path(path)
    tmp = _temporary_sibling(path, directory=directory)
    try:
        yield tmp
        _publish_mode(tmp)
        _replace(tmp, path)
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise


def write_text_atomic(path: Path | str, text: str, /) -> None:
    """Write a text file atomically (UTF-8)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
