"""Pseudonyms and scrubbing of identifying text for ``gaitlab report --anonymize``.

What identifies a patient in a session folder: the patient identifier, the session's date, and
the paths and file names of the recording and of the session folder (clinics name them after
patients). The report therefore replaces the identifier with a pseudonym, withholds the date
(comparisons show the interval in days instead), shows no path, and scrubs those strings and
anything path-like out of every free text it shows (warnings, rejection reasons).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
import secrets
from collections.abc import Iterable
from pathlib import PurePath
from typing import Any

PSEUDONYM_KEY_ENV = "GAITLAB_PSEUDONYM_KEY"
"""Environment variable holding a lab's secret key for stable pseudonyms."""

REMOVED = "[removed]"

_PATH_LIKE = re.compile(
    r"(?<![\w.])(?:[A-Za-z]:)?(?:[\\/][^\s'\"<>,;()\[\]]+)+"  # absolute or rooted paths
    r"|[^\s'\"<>,;()\[\]/\\]+(?:[\\/][^\s'\"<>,;()\[\]/\\]+){2,}"  # relative, 2+ separators
    r"|[^\s'\"<>,;()\[\]]+\.(?:bag|mcap|db3|c3d|bvh)\b",  # recordings by file name
)


def pseudonym(patient_id: str | None, /, *, key: str | None = None) -> str:
    """A pseudonym for a patient identifier.

    Parameters
    ----------
    patient_id : str or None
        The identifier to hide.
    key : str, optional
        A lab's secret (default: the ``GAITLAB_PSEUDONYM_KEY`` environment variable). With a
        key the pseudonym is ``P-`` + 10 hex digits of HMAC-SHA256(key, id): the same patient
        always gets the same pseudonym, and without the key it cannot be reversed by trying
        identifiers. Without a key it is random, different in every report.

    Returns
    -------
    str
        E.g. ``P-3f9a0c11d2``.
    """
    key = key if key is not None else os.environ.get(PSEUDONYM_KEY_ENV)
    if key and patient_id:
        digest = hmac.new(key.encode(), patient_id.encode(), hashlib.sha256).hexdigest()
        return f"P-{digest[:10]}"
    return f"P-{secrets.token_hex(5)}"


def identifying_strings(
    *, patient_ids: Iterable[str | None], paths: Iterable[str | PurePath | None],
    dates: Iterable[str | None] = (),
) -> list[str]:
    """The strings to scrub: identifiers, dates, and each path with its name and stem.

    Strings shorter than 3 characters are left out: removing them would mangle ordinary text.
    """
    found: set[str] = set()
    for pid in patient_ids:
        if pid:
            found.add(str(pid))
    for date in dates:
        if date:
            found.add(str(date))
            found.add(str(date)[:10])
    for path in paths:
        if not path:
            continue
        p = PurePath(str(path))
        found.update({str(path), p.name, p.stem})
        # "session.truth" style stems: the part before the first dot too
        found.add(p.name.split(".")[0])
    return sorted((s for s in found if len(s) >= 3), key=len, reverse=True)


def scrub_text(text: str, secrets_: Iterable[str], /) -> str:
    """Replace each identifying string and every path-like token in ``text`` with ``[removed]``."""
    for s in secrets_:
        if s:
            text = re.sub(re.escape(s), REMOVED, text, flags=re.IGNORECASE)
    return _PATH_LIKE.sub(REMOVED, text)


def scrub(value: Any, secrets_: list[str], /) -> Any:
    """Apply :func:`scrub_text` to every string inside nested dicts, lists and tuples."""
    if isinstance(value, str):
        return scrub_text(value, secrets_)
    if isinstance(value, dict):
        return {k: scrub(v, secrets_) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(scrub(v, secrets_) for v in value)
    return value
