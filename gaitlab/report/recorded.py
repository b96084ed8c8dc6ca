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

__all__ = [
    "curve_title", "reason_text", "speed_source_text", "unmeasured_by_variable", "warning_text"
]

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
    (re.compile(r"event at the recording's start or end"),
     N_("event at the recording's start or end"), lambda: {}),
    (re.compile(r"event near a gap in the keypoints"),
     N_("event near a gap in the keypoints"), lambda: {}),
    (re.compile(r"gaps over (\d+) % of the cycle"),
     N_("gaps over {a} % of the cycle"), lambda a: {"a": a}),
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
"""The reasons :func:`gaitlab.gait.cycles.flag_validity` and
:func:`gaitlab.gait.cycles.unmeasured_reason` write, as patterns and messages."""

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


_UNMEASURED_ANGLES: Final[re.Pattern[str]] = re.compile(
    r"angles not measured in some of the (\d+) valid cycles: (.*)"
)
"""The metrics summary's warning on angles some cycles leave out (:func:`gaitlab.gait.api`)."""


def curve_title(variable: str, /) -> str:
    """A curve variable's title in the report's language (the variable itself if unknown)."""
    from gaitlab.report.figures import CURVE_TITLES

    return _(CURVE_TITLES[variable]) if variable in CURVE_TITLES else variable


def warning_text(recorded: str, /) -> str:
    """A recorded warning in the report's language where it is one the report knows.

    The summary of invalid cycles (``"3 of 33 cycles invalid: reason | reason"``) is translated
    with its reasons, the one of angles left out (``"angles not measured in some of the 11 valid
    cycles: knee_flexion_deg 4"``) with the curves' titles; any other warning is shown as
    recorded.
    """
    left_out = _UNMEASURED_ANGLES.fullmatch(recorded.strip())
    if left_out is not None:
        n_valid, listed = left_out.groups()
        angles = []
        for item in listed.split(", "):
            variable, _sep, n = item.rpartition(" ")
            angles.append(f"{curve_title(variable)}: {n}" if variable else item)
        return _("angles not measured in some of the {n} valid cycles: {angles}").format(
            n=n_valid, angles="; ".join(angles)
        )
    match = _INVALID_CYCLES.fullmatch(recorded.strip())
    if match is None:
        return recorded
    invalid, total, reasons = match.groups()
    listed = " | ".join(reason_text(r) for r in reasons.split(" | "))
    return _("{invalid} of {total} cycles invalid: {reasons}").format(
        invalid=invalid, total=total, reasons=listed
    )


def unmeasured_by_variable(recorded: str, /) -> dict[str, str]:
    """A cycle's ``unmeasured`` entry as ``{variable: its reason in the report's language}``.

    ``"knee_flexion_deg: missing data (62 % of frames), low confidence (0.08)"`` (several
    variables joined by ``"; "``, :func:`gaitlab.gait.api.compute_gait`).
    """
    out = {}
    for part in str(recorded).split(";"):
        variable, _sep, reasons = part.strip().partition(": ")
        if variable:
            out[variable] = ", ".join(reason_text(r) for r in reasons.split(", "))
    return out


def speed_source_text(recorded: str, /) -> str:
    """Where the walking speed came from, in the report's language (as recorded if unknown)."""
    message = _SPEED_SOURCES.get(recorded.strip())
    return _(message) if message else recorded
