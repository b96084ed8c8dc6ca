"""The session's recorded English words, shown in the report's language.

``cycles.csv`` and ``summary.json`` are data files: their rejection reasons and sources stay in
English, as the metrics engine writes them (:func:`gaitlab.gait.cycles.validate_cycles`,
:mod:`gaitlab.gait.spatiotemporal`). The report translates the ones it knows when it shows
them, numbers in the language's decimals; any other text is shown as recorded.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Final

from gaitlab.report.i18n import N_, _, decimal_symbol
from gaitlab.report.keytable import SIDE_NAMES

__all__ = ["reason_text", "speed_source_text", "warning_text"]

def _number(text: str) -> str:
    return text.replace(".", decimal_symbol())


def _sides(*groups: str) -> dict[str, str]:
    return {k: _(SIDE_NAMES[g]) for k, g in zip(("a", "b"), groups, strict=False)}


_REASONS: Final[tuple[tuple[re.Pattern[str], str, Callable[..., dict[str, str]]], ...]] = (
    (re.compile(r"too long \(([\d.]+) s vs median ([\d.]+) s\)"),
     N_("too long ({a} s vs median {b} s)"), lambda a, b: {"a": _number(a), "b": _number(b)}),
    (re.compile(r"too short \(([\d.]+) s vs median ([\d.]+) s\)"),
     N_("too short ({a} s vs median {b} s)"), lambda a, b: {"a": _number(a), "b": _number(b)}),
    (re.compile(r"missing data \((\d+) % of frames\)"),
     N_("missing data ({a} % of frames)"), lambda a: {"a": a}),
    (re.compile(r"event near a gap or the recording's edge"),
     N_("event near a gap or the recording's edge"), lambda: {}),
    (re.compile(r"low confidence \(([\d.]+)\)"),
     N_("low confidence ({a})"), lambda a: {"a": _number(a)}),
    (re.compile(r"turning \((\d+)° over the cycle\)"),
     N_("turning ({a}° over the cycle)"), lambda a: {"a": a}),
    (re.compile(r"no (left|right) toe off"), N_("no {a} toe off"), _sides),
    (re.compile(r"no (left|right) heel strike"), N_("no {a} heel strike"), _sides),
    (re.compile(r"two (left|right) heel strikes"), N_("two {a} heel strikes"), _sides),
    (re.compile(r"(left|right) toe off before the (left|right) heel strike"),
     N_("{a} toe off before the {b} heel strike"), _sides),
)
"""The reasons :func:`gaitlab.gait.cycles.validate_cycles` writes, as patterns and messages."""

_SPEED_SOURCES: Final[dict[str, str]] = {
    "odometry": N_("walker odometry"),
    "walker odometry": N_("walker odometry"),
    "stride": N_("stride length × cadence"),
}


def reason_text(recorded: str, /) -> str:
    """One recorded rejection reason (or several joined by ``; ``) in the report's language."""
    parts = []
    for part in str(recorded).split(";"):
        part = part.strip()
        for pattern, message, fields in _REASONS:
            match = pattern.fullmatch(part)
            if match:
                part = _(message).format(**fields(*match.groups()))
                break
        parts.append(part)
    return "; ".join(p for p in parts if p)


_INVALID_CYCLES: Final[re.Pattern[str]] = re.compile(r"(\d+) of (\d+) cycles invalid: (.*)")
"""The metrics summary's warning on invalid cycles (:func:`gaitlab.gait.api.compute_gait`)."""


def warning_text(recorded: str, /) -> str:
    """A recorded warning in the report's language where it is one the report knows.

    The summary of invalid cycles (``"3 of 33 cycles invalid: reason | reason"``) is translated
    with its reasons; any other warning is shown as recorded.
    """
    match = _INVALID_CYCLES.fullmatch(recorded.strip())
    if match is None:
        return recorded
    invalid, total, reasons = match.groups()
    listed = " | ".join(reason_text(r) for r in reasons.split(" | "))
    return _("{invalid} of {total} cycles invalid: {reasons}").format(
        invalid=invalid, total=total, reasons=listed
    )


def speed_source_text(recorded: str, /) -> str:
    """Where the walking speed came from, in the report's language (as recorded if unknown)."""
    message = _SPEED_SOURCES.get(recorded.strip())
    return _(message) if message else recorded
