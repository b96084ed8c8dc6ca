"""The session metadata a person types (patient id, session date, protocol, notes), checked.

One set of rules for every way metadata comes in: ``gaitlab analyze --patient-id/--session-date``,
a batch manifest row, a sidecar JSON. Each checker returns the cleaned value (``None`` for
nothing given) or raises :class:`~gaitlab.errors.InputError` with a one-line message naming
where the value came from. Light on imports, so the command line answers before the analysis
loads.
"""

from __future__ import annotations

import datetime as dt
import unicodedata
from typing import Any, Final

from gaitlab.errors import InputError

__all__ = [
    "MAX_PATIENT_ID_CHARS", "MAX_TEXT_CHARS", "clean_patient_id", "clean_text",
    "parse_session_date",
]

MAX_PATIENT_ID_CHARS: Final[int] = 128
MAX_TEXT_CHARS: Final[int] = 4000


def _has_control(text: str, *, allow: str = "") -> bool:
    return any(unicodedata.category(c) == "Cc" and c not in allow for c in text)


def clean_patient_id(value: Any, /, *, where: str) -> str | None:
    """Validate a patient id (``None`` or empty → ``None``).

    Raises
    ------
    InputError
        When it is not a string or integer, too long, or holds control characters.
    """
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, str | int):
        raise InputError(f"{where}: patient_id must be a string, got {type(value).__name__}")
    text = str(value).strip()
    if not text:
        return None
    if len(text) > MAX_PATIENT_ID_CHARS:
        raise InputError(
            f"{where}: patient_id is {len(text)} characters long "
            f"(at most {MAX_PATIENT_ID_CHARS} expected)"
        )
    if _has_control(text):
        raise InputError(f"{where}: patient_id {text!r} holds control characters")
    return text


def parse_session_date(value: Any, /, *, where: str) -> str | None:
    """Validate a session date and return it as ISO ``YYYY-MM-DD`` (``None`` or empty → ``None``).

    Accepts an ISO date or an ISO date-time (whose date part is kept).

    Raises
    ------
    InputError
        When the value is not an ISO date.
    """
    if value is None:
        return None
    if not isinstance(value, str):
        raise InputError(
            f"{where}: session_date must be an ISO date string YYYY-MM-DD, got {value!r}"
        )
    text = value.strip()
    if not text:
        return None
    try:
        return dt.date.fromisoformat(text).isoformat()
    except ValueError:
        pass
    try:
        return dt.datetime.fromisoformat(text).date().isoformat()
    except ValueError as err:
        raise InputError(
            f"{where}: session_date {text!r} is not an ISO date (expected YYYY-MM-DD)"
        ) from err


def clean_text(value: Any, /, *, name: str, where: str, multiline: bool) -> str | None:
    """Validate a free-text field (``None`` or empty → ``None``)."""
    if value is None:
        return None
    if not isinstance(value, str | int | float) or isinstance(value, bool):
        raise InputError(f"{where}: {name} must be text, got {type(value).__name__}")
    text = str(value).strip()
    if not text:
        return None
    if len(text) > MAX_TEXT_CHARS:
        raise InputError(f"{where}: {name} is longer than {MAX_TEXT_CHARS} characters")
    if _has_control(text, allow="\n\t\r" if multiline else ""):
        raise InputError(f"{where}: {name} holds control characters")
    return text
