"""Every real motion-capture file of tests/data (C3D, TRC, BVH): analysed, events vs the labels.

For each file: the marker set recognised, the heel fallback used (if any), and where the file
labels its events, the heel-strike and toe-off errors (median and 95th percentile of the absolute
error of each labelled event against the nearest detected one of the same side and kind, within
±150 ms) and the cadence error. For each labelled file that has heel markers, the same again with
its heel markers removed, which measures the fallback (the ankle) where the truth is known.

Run: ``.venv/bin/python examples/mocap_validation.py [FOLDER ...]``
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from gaitlab.gait import EventOptions, metrics_from_c3d
from gaitlab.gait.api import metrics_from_motion
from gaitlab.gait.motion import RecordedMotion, mocap_to_keypoints
from gaitlab.gait.validation import labelled_cadence
from gaitlab.mocap.c3d import read_c3d

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = (ROOT / "tests" / "data" / "mocap", ROOT / "tests" / "data" / "c3d")
SUFFIXES = (".c3d", ".trc", ".bvh")
WINDOW_S = 0.15


def event_errors_ms(detected: pd.DataFrame, labelled: pd.DataFrame, kind: str) -> np.ndarray:
    """|labelled − nearest detected| (ms) per labelled event of a kind (NaN: none in ±150 ms)."""
    out = []
    for side in ("left", "right"):
        det = detected[(detected.side == side) & (detected.kind == kind)].time_s.to_numpy()
        for t in labelled[(labelled.side == side) & (labelled.kind == kind)].time_s:
            err = np.min(np.abs(det - t)) if len(det) else np.inf
            out.append(1e3 * err if err <= WINDOW_S else np.nan)
    return np.asarray(out, dtype=np.float64)


@functools.cache
def force_plate_contacts(
    path: Path, *, threshold_n: float = 20.0, min_contact_s: float = 0.25
) -> list[tuple[float, float]]:
    """Foot contacts on a C3D's force plates: (on, off) times on the trial's time base, s.

    The vertical force less its 10th percentile (the plate's offset) above ``threshold_n`` for
    at least ``min_contact_s``, starting and ending inside the trial; an independent reference
    for the heel strikes and toe offs of the feet that land on a plate.
    """
    import ezc3d

    c3d = ezc3d.c3d(str(path), extract_forceplat_data=True)
    rate = float(c3d["header"]["points"]["frame_rate"])
    start_s = c3d["header"]["points"]["first_frame"] / rate
    duration_s = c3d["data"]["points"].shape[2] / rate
    contacts = []
    for plate in c3d["data"].get("platform", []):
        fz = np.abs(np.asarray(plate["force"], dtype=np.float64)[2])
        if fz.size == 0 or not np.isfinite(fz).any():
            continue
        above = (fz - np.nanpercentile(fz, 10)) > threshold_n
        edges = np.flatnonzero(np.diff(above.astype(int)))
        for on, off in zip(edges[::2] + 1, edges[1::2] + 1, strict=False):
            if above[on] and (off - on) * duration_s / fz.size >= min_contact_s:
                scale = duration_s / fz.size
                contacts.append((start_s + on * scale, start_s + off * scale))
    return sorted(contacts)


def _plate_errors_ms(result: Any, contacts: list[tuple[float, float]]) -> tuple[list, list]:
    """Detected − plate contact (ms) per contact: nearest heel strike / toe off of either side."""
    hs = result.events[result.events.kind == "heel_strike"].time_s.to_numpy()
    to = result.events[result.events.kind == "toe_off"].time_s.to_numpy()
    e_hs = [1e3 * float(hs[np.argmin(np.abs(hs - on))] - on) for on, _ in contacts]
    e_to = [1e3 * float(to[np.argmin(np.abs(to - off))] - off) for _, off in contacts]
    return e_hs, e_to


def _row(path: Path, result: Any, trial: Any, *, label: str) -> dict[str, Any]:
    s = result.summary
    row: dict[str, Any] = {
        "file": label,
        "marker_set": s.get("marker_set"),
        "fallback": "; ".join(f"{k}: {v}" for k, v in (s.get("heel_fallback") or {}).items())
        or "none",
        "cycles_valid": s["n_cycles"]["valid_left"] + s["n_cycles"]["valid_right"],
        "cadence": s["parameters"]["cadence_steps_per_min"]["both"]["mean"],
        "labelled": len(trial.events),
    }
    if path.suffix.lower() == ".c3d":
        contacts = force_plate_contacts(path)
        row["plate_hs_ms"], row["plate_to_ms"] = _plate_errors_ms(result, contacts)
    if len(trial.events):
        lo, hi = trial.events.time_s.min() - 0.05, trial.events.time_s.max() + 0.05
        inside = result.events[result.events.time_s.between(lo, hi)]
        for kind, key in (("heel_strike", "hs"), ("toe_off", "to")):
            err = event_errors_ms(result.events, trial.events, kind)
            row[f"{key}_errors_ms"] = err
            row[f"{key}_median_ms"] = float(np.nanmedian(err)) if np.isfinite(err).any() else np.nan
            row[f"{key}_p95_ms"] = (
                float(np.nanpercentile(err, 95)) if np.isfinite(err).any() else np.nan
            )
            row[f"{key}_missed"] = int(np.isnan(err).sum())
        lab, det = labelled_cadence(trial.events), labelled_cadence(inside)
        row["cadence_error_pct"] = 100.0 * (det - lab) / lab
    return row


def validate(
    folders: tuple[Path, ...] = DEFAULT, *, options: EventOptions | None = None
) -> list[dict[str, Any]]:
    """Per-file rows: every motion file as it is, then each labelled file without its heels."""
    rows = []
    files = sorted(p for f in folders for p in f.iterdir() if p.suffix.lower() in SUFFIXES)
    for path in files:
        result, trial = metrics_from_c3d(path, event_options=options, events="detect")
        rows.append(_row(path, result, trial, label=path.name))
    for path in files:
        if path.suffix.lower() != ".c3d":
            continue
        trial = read_c3d(path)
        if not len(trial.events):
            continue
        result, trial = without_heel_markers(trial, options=options)
        if result is not None:
            rows.append(_row(path, result, trial, label=f"{path.name} without heel markers"))
    return rows


def without_heel_markers(trial: Any, *, options: EventOptions | None = None) -> tuple[Any, Any]:
    """The metrics of a trial whose heel markers are removed (the fallback's figures).

    Returns ``(None, trial)`` when the trial has no heel markers to remove.
    """
    _, _, info = mocap_to_keypoints(trial)
    if info.get("heel_fallback"):
        return None, trial
    heels = {lab for k in ("l_heel", "r_heel") for lab in info["sources"].get(k, [])}
    trial = dataclasses.replace(
        trial, markers={k: v for k, v in trial.markers.items() if k not in heels}
    )
    time_s, kp, info = mocap_to_keypoints(trial)
    info["format"] = "C3D"
    motion = RecordedMotion(trial=trial, time_s=time_s, keypoints_m=kp, info=info)
    return metrics_from_motion(motion, event_options=options, min_cycles=1, events="detect"), trial


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.ERROR)
    folders = tuple(Path(a) for a in argv[1:]) or DEFAULT
    rows = validate(folders)
    print(
        "| file | marker set | fallback | HS median / p95 | TO median / p95 | cadence "
        "| HS − plate contact, ms |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if r["labelled"]:
            hs = f"{r['hs_median_ms']:.1f} / {r['hs_p95_ms']:.1f} ms"
            to = f"{r['to_median_ms']:.1f} / {r['to_p95_ms']:.1f} ms"
            cad = f"{r['cadence_error_pct']:+.2f} %"
        else:
            hs = to = "no labels"
            cad = f"{r['cadence']:.1f} steps/min"
        plates = ", ".join(f"{e:+.0f}" for e in r.get("plate_hs_ms", [])) or "none"
        print(
            f"| {r['file']} | {r['marker_set']} | {r['fallback']} | {hs} | {to} | {cad} | "
            f"{plates} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
