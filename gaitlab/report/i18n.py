"""The languages of the report, the history page, the batch index and the overlay video.

Every string a physician reads is an English message looked up in a gettext catalogue
(``gaitlab/report/locale/{pt,es}/LC_MESSAGES/gaitlab.po``, compiled to ``gaitlab.mo`` beside it
and shipped as package data); English is the messages themselves. The language in use is a
context variable set by :func:`use_language`, so the report's Python code marks a string with
:func:`_` and the templates with Jinja2's i18n extension (``{{ _("…") }}``, ``{% trans %}``),
both reading the same catalogue. Numbers keep the report's fixed decimals with the language's
decimal separator, dates are written in the language's long form (Babel's CLDR data); units stay
SI, and the column names of CSV files stay English.

The catalogues are extracted and checked with Babel (``tests/report/test_report_i18n.py`` fails on a
message without a translation, or on a ``.mo`` that is older than its ``.po``); the clinical
terms are the physiotherapists' own (European Portuguese: cadência, comprimento do passo, fase de
apoio; Spanish: cadencia, longitud del paso, fase de apoyo).
"""

from __future__ import annotations

import contextlib
import contextvars
import datetime as dt
import functools
import gettext
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Final

from gaitlab.errors import InputError

__all__ = [
    "LANGUAGES",
    "N_",
    "_",
    "active_language",
    "decimal_symbol",
    "default_language",
    "format_date",
    "format_datetime",
    "ngettext",
    "resolve_language",
    "use_language",
]

LANGUAGES: Final[tuple[str, ...]] = ("en", "pt", "es")
"""The report's languages: English, European Portuguese, Spanish (Spain)."""
BABEL_LOCALES: Final[dict[str, str]] = {"en": "en_GB", "pt": "pt_PT", "es": "es_ES"}
"""The CLDR locale each language formats numbers and dates by."""
LOCALE_DIR: Final[Path] = Path(__file__).resolve().parent / "locale"
DOMAIN: Final[str] = "gaitlab"

_ACTIVE: contextvars.ContextVar[str] = contextvars.ContextVar("gaitlab_language", default="en")


def default_language() -> str:
    """The language of the environment's locale, when gaitlab speaks it; English otherwise.

    ``LANGUAGE`` (a colon-separated preference list), ``LC_ALL``, ``LC_MESSAGES``, ``LANG``: the
    first one set decides.
    """
    for var in ("LANGUAGE", "LC_ALL", "LC_MESSAGES", "LANG"):
        value = os.environ.get(var, "")
        if not value:
            continue
        for part in value.split(":"):
            code = part.split(".")[0].split("_")[0].split("-")[0].lower()
            if code in LANGUAGES:
                return code
        if var != "LANGUAGE":
            return "en"  # a set locale that gaitlab does not speak: English
    return "en"


def resolve_language(language: str | None, /) -> str:
    """``language`` checked (``pt_PT`` and ``pt-BR`` name ``pt``), or the environment's.

    Raises
    ------
    InputError
        For a language gaitlab has no catalogue for.
    """
    if language is None or language == "":
        return default_language()
    code = language.replace("-", "_").split("_")[0].lower()
    if code not in LANGUAGES:
        raise InputError(
            f"--language must be one of {', '.join(LANGUAGES)}, got {language!r}"
        )
    return code


@functools.cache
def _translations(language: str) -> gettext.NullTranslations:
    if language == "en":
        return gettext.NullTranslations()
    mo = LOCALE_DIR / language / "LC_MESSAGES" / f"{DOMAIN}.mo"
    try:
        with mo.open("rb") as fh:
            return gettext.GNUTranslations(fh)
    except OSError as err:
        raise InputError(
            f"the {language} message catalogue {mo} cannot be read ({err.strerror}); "
            "reinstall gaitlab"
        ) from err


@contextlib.contextmanager
def use_language(language: str | None, /) -> Iterator[str]:
    """Speak ``language`` (see :func:`resolve_language`) inside the block; yield its code."""
    code = resolve_language(language)
    _translations(code)  # fail here, not halfway through a report
    token = _ACTIVE.set(code)
    try:
        yield code
    finally:
        _ACTIVE.reset(token)


def active_language() -> str:
    """The language in use (``en`` outside :func:`use_language`)."""
    return _ACTIVE.get()


def _(message: str, /) -> str:
    """``message`` in the language in use."""
    return _translations(_ACTIVE.get()).gettext(message)


def ngettext(singular: str, plural: str, n: int, /) -> str:
    """The singular or plural form of a message for ``n``, in the language in use."""
    return _translations(_ACTIVE.get()).ngettext(singular, plural, n)


def N_(message: str, /) -> str:
    """Mark ``message`` for the catalogue without translating it (translated where shown)."""
    return message


def decimal_symbol() -> str:
    """The decimal separator of the language in use (``,`` in Portuguese and Spanish)."""
    return _decimal_symbol(_ACTIVE.get())


@functools.cache
def _decimal_symbol(language: str) -> str:
    from babel.numbers import get_decimal_symbol

    return str(get_decimal_symbol(BABEL_LOCALES[language]))


def format_date(value: str | dt.date | None, /) -> str | None:
    """A date in the long form of the language in use (``4 de março de 2026``).

    A string that is not an ISO date (``YYYY-MM-DD``) is returned as it is: the session date is
    what the user typed.
    """
    if value is None:
        return None
    if isinstance(value, str):
        try:
            day = dt.date.fromisoformat(value)
        except ValueError:
            return value
    else:
        day = value
    from babel.dates import format_date as babel_date

    return str(babel_date(day, format="long", locale=BABEL_LOCALES[_ACTIVE.get()]))


def format_datetime(value: dt.datetime, /) -> str:
    """A UTC instant as the language writes date and time (``04/03/2026, 13:05 UTC``)."""
    from babel.dates import format_datetime as babel_datetime

    text = babel_datetime(
        value.astimezone(dt.UTC), format="medium", locale=BABEL_LOCALES[_ACTIVE.get()],
        tzinfo=dt.UTC,
    )
    return f"{text} UTC"
