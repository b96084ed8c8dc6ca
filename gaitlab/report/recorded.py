"""The session's recorded English words, shown in the report's language.

``cycles.csv``, ``summary.json`` and ``run.json`` are data files: their rejection reasons,
sources, warnings, filter and calibration records stay in English, as the engine writes them
(:func:`gaitlab.gait.cycles.validate_cycles`, :mod:`gaitlab.gait.spatiotemporal`,
:mod:`gaitlab.gait.api`, :mod:`gaitlab.floor`, :mod:`gaitlab.bags.read`). The report
translates the ones it knows when it shows them, numbers in the language's decimals; any other
text (a message of a library, a model trainer's own note) is shown as recorded.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from typing import Any, Final

from gaitlab.report.i18n import N_, _, decimal_symbol, ngettext
from gaitlab.report.keytable import SIDE_NAMES

__all__ = [
    "CAMERA_NAMES", "calibration_source_text", "calibration_text", "camera_names",
    "curve_title", "despike_text", "filter_text",
    "reason_text", "speed_source_text", "training_data_text", "unmeasured_by_variable",
    "warning_text",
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
    (re.compile(r"missing data \((\d+) % of frames, (\d+) % beyond the image's edge\)"),
     N_("missing data ({a} % of frames, {b} % beyond the image's edge)"),
     lambda a, b: {"a": a, "b": b}),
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


CAMERA_NAMES: dict[str, str] = {
    "posture_camera": N_("posture (upper)"), "gait_camera": N_("gait (lower)"),
}
"""The walker's cameras as the report names them (messages of the catalogue)."""


def camera_names(cameras: Any, /) -> str:
    """Camera ids (one, or a list) as the report names them; other values as recorded."""
    if isinstance(cameras, str):
        return _(CAMERA_NAMES.get(cameras, cameras))
    if not isinstance(cameras, (list, tuple)):
        return str(cameras)  # not a list: shown as recorded
    return ", ".join(_(CAMERA_NAMES.get(str(c), str(c))) for c in cameras)


_AXES: Final[dict[str, str]] = {"height": N_("height"), "pitch": N_("pitch"), "roll": N_("roll")}

_RIG_PART: Final[re.Pattern[str]] = re.compile(
    r"(height|pitch|roll) ([-+\d.]+)( m|°) vs floor ([-+\d.]+)( m|°) \(([-+\d.]+)( cm|°)\)"
)
"""A difference of :meth:`gaitlab.floor.FloorCheck.warning` (``pitch -40.5° vs floor -44.0°
(-3.5°)``, ``height 0.451 m vs floor 0.402 m (+4.9 cm)``)."""


def _rig_parts(text: str) -> str:
    """A rig self-check's differences (``height 0.451 m vs floor 0.402 m (+4.9 cm)``)."""
    parts = []
    for part in text.split("; "):
        m = _RIG_PART.fullmatch(part)
        parts.append(part if m is None else _(
            "{what} {a}{unit} vs floor {b}{unit} ({d}{d_unit})"
        ).format(what=_(_AXES[m[1]]), a=_number(m[2]), unit=m[3], b=_number(m[4]),
                 d=_number(m[6]), d_unit=m[7]))
    return "; ".join(parts)


_WARNINGS: Final[tuple[tuple[re.Pattern[str], str, Callable[..., dict[str, str]]], ...]] = (
    (re.compile(r"legs only: the pelvis and hips are never seen; the events, heading and speed "
                r"rest on the knees' midpoint averaged over ([\d.]+) s instead \(the trunk's "
                r"angles only where the pelvis is seen\)"),
     N_("legs only: the pelvis and hips are never seen; the events, heading and speed rest on "
        "the knees' midpoint averaged over {a} s instead (the trunk's angles only where the "
        "pelvis is seen)"), lambda a: {"a": _number(a)}),
    (re.compile(r"legs only: the pelvis is missing, or more than (\d+) cm off its place over "
                r"the knees, in (\d+) % of the frames that show the knees; the events, heading "
                r"and speed rest on the knees' midpoint averaged over ([\d.]+) s instead "
                r"\(the trunk's angles only where the pelvis is seen\)"),
     N_("legs only: the pelvis is missing, or more than {a} cm off its place over the knees, "
        "in {b} % of the frames that show the knees; the events, heading and speed rest on the "
        "knees' midpoint averaged over {c} s instead (the trunk's angles only where the pelvis "
        "is seen)"), lambda a, b, c: {"a": a, "b": b, "c": _number(c)}),
    (re.compile(r"(\d+) % of frames lie in gaps longer than ([\d.]+) s of the pelvis or the "
                r"feet; cycles there are not measured"),
     N_("{a} % of frames lie in gaps longer than {b} s of the pelvis or the feet; cycles there "
        "are not measured"), lambda a, b: {"a": a, "b": _number(b)}),
    (re.compile(r"rig self-check: the (\w+) is not where its calibration \((.+)\) puts it — "
                r"(.+) \(tolerance ([\d.]+) cm / ([\d.]+)°\); the camera may have been knocked "
                r"or re-mounted: recalibrate \(gaitlab calibrate\)"),
     N_("rig self-check: the {camera} camera is not where its calibration ({source}) puts it — "
        "{parts} (tolerance {cm} cm / {deg}°); the camera may have been knocked or re-mounted: "
        "recalibrate (gaitlab calibrate)"),
     lambda cam, src, parts, cm, deg: {"camera": camera_names(cam), "source": src,
                                       "parts": _rig_parts(parts), "cm": _number(cm),
                                       "deg": _number(deg)}),
    (re.compile(r"the (left|right) ankle is at the top edge of the gait camera's image in "
                r"(\d+) % of the frame sets \(beyond it in swing: a tall subject or a steep "
                r"mounting\); the knee and ankle angles leave those frame sets out"),
     N_("the {side} ankle is at the top edge of the gait camera's image in {a} % of the frame "
        "sets (beyond it in swing: a tall subject or a steep mounting); the knee and ankle "
        "angles leave those frame sets out"),
     lambda side, a: {"side": _(SIDE_NAMES[side]), "a": a}),
    (re.compile(r"the (left|right) foot's 3D position lies (\d+) px \(median\) from the points "
                r"the gait camera saw it at: the step lengths, their symmetry index and the ankle "
                r"angle of that side are not reliable"),
     N_("the {side} foot's 3D position lies {a} px (median) from the points the gait camera saw "
        "it at: the step lengths, their symmetry index and the ankle angle of that side are not "
        "reliable"),
     lambda side, a: {"side": _(SIDE_NAMES[side]), "a": a}),
    (re.compile(r"rig self-check not done: (.+)"), N_("rig self-check not done: {a}"),
     lambda a: {"a": a}),
    (re.compile(r"recording cut short: (.+) could not be read as written \((.+)\); (\d+) "
                r"complete messages were recovered by reading it front to back, up to "
                r"([\d.]+) s after its first message — the session ends there"),
     N_("recording cut short: {name} could not be read as written ({reason}); {n} complete "
        "messages were recovered by reading it front to back, up to {s} s after its first "
        "message — the session ends there"),
     lambda name, reason, n, s: {"name": name, "reason": reason, "n": n, "s": _number(s)}),
    (re.compile(r"recording read front to back: (.+) could not be read as written \((.+)\), "
                r"but its file is complete; all (\d+) messages \(([\d.]+) s\) were read"),
     N_("recording read front to back: {name} could not be read as written ({reason}), but "
        "its file is complete; all {n} messages ({s} s) were read"),
     lambda name, reason, n, s: {"name": name, "reason": reason, "n": n, "s": _number(s)}),
)
"""Warnings of the engine, the floor check and the bag reader, as patterns and messages."""

_TOO_FEW_CYCLES: Final[re.Pattern[str]] = re.compile(
    r"(.+): (\d+) valid gait cycles? \((\d+) found from (\d+) heel strikes\); at least (\d+) "
    r"are needed for a summary"
)
"""The metrics engine's refusal of a session with too few valid cycles (:mod:`gaitlab.gait.api`)."""


def warning_text(recorded: str, /) -> str:
    """A recorded warning in the report's language where it is one the report knows.

    The summary of invalid cycles (``"3 of 33 cycles invalid: reason | reason"``) is translated
    with its reasons, the one of angles left out (``"angles not measured in some of the 11 valid
    cycles: knee_flexion_deg 4"``) with the curves' titles, those of :data:`_WARNINGS` with
    their numbers; ``"gait metrics: …"`` has its message translated; any other warning is
    shown as recorded.
    """
    text = recorded.strip()
    if text.startswith("gait metrics: "):
        return _("gait metrics: {error}").format(error=warning_text(text[len("gait metrics: "):]))
    left_out = _UNMEASURED_ANGLES.fullmatch(text)
    if left_out is not None:
        n_valid, listed = left_out.groups()
        angles = []
        for item in listed.split(", "):
            variable, _sep, n = item.rpartition(" ")
            angles.append(f"{curve_title(variable)}: {n}" if variable else item)
        return _("angles not measured in some of the {n} valid cycles: {angles}").format(
            n=n_valid, angles="; ".join(angles)
        )
    match = _INVALID_CYCLES.fullmatch(text)
    if match is not None:
        invalid, total, reasons = match.groups()
        listed = " | ".join(reason_text(r) for r in reasons.split(" | "))
        return _("{invalid} of {total} cycles invalid: {reasons}").format(
            invalid=invalid, total=total, reasons=listed
        )
    few = _TOO_FEW_CYCLES.fullmatch(text)
    if few is not None:
        source, n_valid, found, strikes, needed = few.groups()
        return ngettext(
            "{source}: {n} valid gait cycle ({found} found from {strikes} heel strikes); at "
            "least {needed} are needed for a summary",
            "{source}: {n} valid gait cycles ({found} found from {strikes} heel strikes); at "
            "least {needed} are needed for a summary", int(n_valid),
        ).format(source=source, n=n_valid, found=found, strikes=strikes, needed=needed)
    for pattern, message, fields in _WARNINGS:
        found = pattern.fullmatch(text)
        if found is not None:
            return _(message).format(**fields(*found.groups()))
    return recorded


_KINDS: Final[dict[str, str]] = {
    "simulated": N_("simulated"), "swdb": N_("Smart Walker Database"), "real": N_("real"),
}
_TRAINING: Final[re.Pattern[str]] = re.compile(
    r"(\d+) sessions \(([^)]*)\), (\d+) frame sets at ([\d.]+) Hz, (\d+) subjects(.*)"
)
_TRAINING_STEPS: Final[re.Pattern[str]] = re.compile(
    r" \(steps (\d+)-(\d+); the first (\d+) on (\d+) of them\)"
)


def training_data_text(recorded: str, /) -> str:
    """A model's ``training_data`` (:meth:`gaitlab.train.dataset.SessionDataset.describe`).

    The description gaitlab writes, and the staged-training note, in the report's language;
    anything else a trainer added is shown as recorded.
    """
    m = _TRAINING.fullmatch(recorded.strip())
    if m is None:
        return recorded
    kinds = ", ".join(_(_KINDS[k]) if k in _KINDS else k for k in m[2].split(", "))
    text = _("{n} sessions ({kinds}), {frames} frame sets at {hz} Hz, {subjects} subjects").format(
        n=m[1], kinds=kinds, frames=m[3], hz=_number(m[4]), subjects=m[5]
    )
    rest = m[6]
    steps = _TRAINING_STEPS.fullmatch(rest)
    if steps is not None:
        rest = " " + _("(steps {a}–{b}; the first {c} on {d} of them)").format(
            a=steps[1], b=steps[2], c=steps[3], d=steps[4]
        )
    return text + rest


def filter_text(recorded: Any, /) -> str:
    """``run.json``'s ``filter`` as a sentence (the filter's name and parameters)."""
    if not isinstance(recorded, Mapping) or not recorded:
        return str(recorded) if recorded else _("not available")
    name = recorded.get("name")
    try:
        if name == "butterworth_zero_phase":
            return _("zero-phase Butterworth low-pass, order {order}, cut-off {cutoff} Hz; "
                     "gaps up to {gap} s filled").format(
                order=int(recorded["order"]), cutoff=_number(f"{float(recorded['cutoff_hz']):g}"),
                gap=_number(f"{float(recorded['max_gap_s']):g}"))
        if name == "one_euro":
            return _("One-Euro (Casiez, Roussel & Vogel 2012), minimum cut-off {a} Hz, β {b}, "
                     "derivative cut-off {c} Hz").format(
                a=_number(f"{float(recorded['min_cutoff_hz']):g}"),
                b=_number(f"{float(recorded['beta']):g}"),
                c=_number(f"{float(recorded['d_cutoff_hz']):g}"))
    except (KeyError, TypeError, ValueError):
        pass  # a record of another shape: shown as recorded
    if name == "none":
        return _("none")
    return ", ".join(f"{k} = {v}" for k, v in recorded.items())


def despike_text(recorded: Any, /) -> str:
    """``run.json``'s ``toe_despike`` as a sentence; empty where none ran.

    What the Hampel identifier of :func:`gaitlab.filters.despike.despike_segments` did before the
    low-pass: its window, threshold and floor, and the share of each toe's frames it replaced.
    """
    if not isinstance(recorded, Mapping) or not recorded:
        return ""
    try:
        replaced = recorded["replaced_fraction"]
        left, right = (100.0 * float(replaced[f"{p}toe"]) for p in ("l_", "r_"))
        return _("toe spikes replaced before it (Hampel identifier on each toe's offset from its "
                 "ankle, ± {window} s, {k} scaled MADs, at least {floor} cm): {left} % of the "
                 "left toe's frames, {right} % of the right's").format(
            window=_number(f"{float(recorded['half_window_s']):g}"),
            k=_number(f"{float(recorded['k_mad']):g}"),
            floor=_number(f"{100.0 * float(recorded['floor_m']):g}"),
            left=_number(f"{left:.1f}"), right=_number(f"{right:.1f}"))
    except (KeyError, TypeError, ValueError):
        return ", ".join(f"{k} = {v}" for k, v in recorded.items())  # as recorded


_STATUSES: Final[dict[str, str]] = {
    "ok": N_("agrees"), "flagged": N_("flagged"), "no floor": N_("no floor in view"),
    "from floor": N_("from its floor"), "documented mounting": N_("documented mounting"),
}


def _status(status: Any, /) -> str:
    """A camera's rig self-check status in the language (as recorded when unknown)."""
    return _(_STATUSES[str(status)]) if str(status) in _STATUSES else str(status)


def calibration_source_text(source: Any, /) -> str:
    """Where the calibration came from, as a phrase of the language.

    ``bag``, ``floor``, ``bag + floor (camera)`` or a calibration file's name.
    """
    text = str(source)
    if text == "bag":
        return _("from the recording")
    if text == "floor":
        return _("from the floor")
    if text == "uncalibrated":
        return _("none: the walker's documented mounting")
    m = re.fullmatch(r"bag \+ uncalibrated \((.+)\)", text)
    if m is not None:
        return _("from the recording; the walker's documented mounting for {cameras}").format(
            cameras=camera_names(m[1].split(", "))
        )
    m = re.fullmatch(r"bag \+ floor \((.+)\)", text)
    if m is not None:
        return _("from the recording, and the floor for {cameras}").format(
            cameras=camera_names(m[1].split(", "))
        )
    return _("from {file}").format(file=text)


def calibration_text(run: Mapping[str, Any], /) -> str:
    """How the cameras' pose was found: from the floor (no tf), or checked against it.

    The figures are ``run.json``'s ``input.floor_calibration`` and ``rig_check``; "" when
    neither is recorded, "not available" when they are not of the shape analyze writes.
    """
    try:
        return _calibration_text(run)
    except (AttributeError, KeyError, TypeError, ValueError):  # a record of another shape
        return _("not available")


def _calibration_text(run: Mapping[str, Any], /) -> str:
    inp = run.get("input") if isinstance(run.get("input"), Mapping) else {}
    floor = inp.get("floor_calibration") if isinstance(inp, Mapping) else None
    if isinstance(floor, Mapping):
        parts = [
            _("{camera}: height {height} m, pitch {pitch}°, roll {roll}° from the floor in "
              "{used} of {tried} depth frames (x, y, yaw: the walker's documented mounting)"
              ).format(camera=camera_names(cam), height=_number(f"{f['height_m']:.3f}"),
                       pitch=_number(f"{f['pitch_deg']:+.1f}"),
                       roll=_number(f"{f['roll_deg']:+.1f}"), used=f["frames_used"],
                       tried=f["frames_tried"])
            for cam, f in floor.get("cameras", {}).items()
        ]
        parts += [_("{camera}: no floor in view, the walker's documented mounting").format(
            camera=camera_names(cam)) for cam in floor.get("documented_mounting", [])]
        return _("no calibration in the recording; {cameras}").format(cameras="; ".join(parts))
    check = run.get("rig_check")
    if not isinstance(check, Mapping):
        return ""
    tol = check.get("tolerance", {})
    states = [
        f"{camera_names(cam)} {_status(e.get('status'))}"
        for cam, e in check.get("cameras", {}).items()
    ]
    return _("{source}; checked against the floor each camera sees (tolerance {cm} cm / "
             "{deg}°): {states}").format(
        source=calibration_source_text(check.get("calibration_source")),
        cm=_number(f"{100 * float(tol.get('height_m', 0)):g}"),
        deg=_number(f"{float(tol.get('angle_deg', 0)):g}"), states=", ".join(states))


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
