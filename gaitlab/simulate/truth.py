"""Ground truth of a simulated motion: per-cycle values, their definitions, and their files.

The truth is what the motion was built with: the event instants the generator scheduled and the
keypoints it placed, evaluated at exactly those instants — never re-detected or filtered. The
metrics engine (``gaitlab.gait``) is checked against these tables, so it must follow the same
definitions, written here once.

Definitions
-----------
Frames: the walker frame (x forward = the local progression direction, y left, z up) at each
instant is the local progression frame; world positions are the walker frame composed with the
walker's pose (``Motion.walker_pose_world``).

A **cycle** of a side runs from one heel strike of that side (``start_s``) to its next heel strike
(``end_s``), with that side's toe off (``toe_off_s``) in between. ``cycle`` numbers the cycles of
each side from 0 in time order; only cycles with both heel strikes inside the recording are listed.

- ``stride_time_s`` = end − start; ``cadence_steps_per_min`` = 120 / stride_time_s.
- ``stance_pct`` = (toe_off − start) / stride_time × 100; ``swing_pct`` = 100 − stance_pct.
- ``double_support_pct``: total time within [start, end] during which both feet are on the
  ground (each foot from its heel strike to its toe off), / stride_time × 100.
- The step values belong to the step that ENDS the cycle: ``step_time_s`` = end − the last
  contralateral heel strike before it; ``step_length_m`` = walker-frame x of the ipsilateral
  ankle minus that of the contralateral ankle at the ending heel strike (distance along the local
  progression direction); ``step_width_m`` = |difference of their walker-frame y| at that instant.
  The ankle is the foot's reference point here, as it is for a pose session in the metrics
  engine (:func:`gaitlab.gait.feet.rear_foot`).
- ``stride_length_m`` = straight-line distance in the world between the ipsilateral ankle's
  positions at the start and end heel strikes; ``speed_m_s`` = stride_length / stride_time.
- Knee flexion (:func:`knee_flexion_deg`): the angle between the thigh (hip→knee) and the shank
  (knee→ankle), in 3D, 0° = straight, flexion positive: the simulated body's knee joint angle.
  ``knee_rom_deg`` = max − min and ``knee_flexion_max_deg`` = max over the cycle.
- Thigh inclination (:func:`thigh_inclination_deg`): the sagittal-plane angle of the thigh
  (hip→knee) from the downward vertical, forward positive (x–z plane of the walker frame): a
  thigh angle, independent of the trunk (not the hip angle, which is against the pelvis).
  ``thigh_rom_deg`` = max − min over the cycle.
- Ankle dorsiflexion (:func:`ankle_dorsiflexion_deg`): the foot (ankle→toe) against the shank
  (knee→ankle) in the sagittal plane (x–z of the walker frame), 0° = foot perpendicular to the
  shank, dorsiflexion positive, as :mod:`gaitlab.gait.kinematics` defines it;
  ``ankle_rom_deg`` = max − min over the cycle.
- Trunk inclination (:func:`trunk_inclination_deg`): the pelvis→neck line's angle to the vertical,
  projected on the sagittal plane (x–z; **forward positive**) and on the frontal plane (y–z;
  **positive towards the subject's left, +y**); ``trunk_inclination_*_deg`` = its mean over the
  cycle.

Angle summaries over a cycle use the motion's dense samples with start ≤ t ≤ end.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Final

import numpy as np
import pandas as pd

from gaitlab.errors import InputError
from gaitlab.io.atomic import write_text_atomic
from gaitlab.skeleton import (
    CYCLE_ID_COLUMNS,
    CYCLE_PARAMETERS,
    EVENT_COLUMNS,
    KEYPOINT_INDEX,
    SIDES,
    events_table,
)

# parameters of gaitlab.skeleton.CYCLE_PARAMETERS that the generator does not build directly
_NOT_TRUE_VALUES = frozenset(
    {
        "single_support_pct",
        "knee_flexion_max_timing_pct",
        "hip_rom_deg",  # the hip against the pelvis: the parametric body has no pelvis frame
        "pelvic_obliquity_rom_deg",
        "shoulder_flexion_rom_deg",
        "elbow_flexion_rom_deg",
    }
)

CYCLE_COLUMNS: Final[tuple[str, ...]] = tuple(
    c for c in CYCLE_ID_COLUMNS + CYCLE_PARAMETERS if c not in _NOT_TRUE_VALUES
)
"""Columns of the true cycles table, in order: a subset of the measured one's, same names."""

EVENTS_FILE: Final[str] = "events.csv"
CYCLES_FILE: Final[str] = "cycles.csv"
SCENARIO_FILE: Final[str] = "scenario.json"
TRAJECTORIES_FILE: Final[str] = "trajectories_walker.csv"
POSTURE_TRAJECTORIES_FILE: Final[str] = "trajectories_posture_camera.csv"
KEYPOINTS_2D_FILE: Final[str] = "keypoints_2d.csv"
TRUTH_FILES: Final[tuple[str, ...]] = (
    SCENARIO_FILE, TRAJECTORIES_FILE, POSTURE_TRAJECTORIES_FILE, KEYPOINTS_2D_FILE,
    EVENTS_FILE, CYCLES_FILE,
)
"""The files of a truth folder (docs/contracts.md, "Simulated session on disk"): this module
owns the truth's layout, and every reader (the accuracy figures, the video, the agreement
study) takes the names from here."""
TRUTH_SUFFIX: Final[str] = ".truth"


def truth_path(bag_path: Path | str, /) -> Path:
    """The ground-truth folder of a simulated bag: ``x.bag`` or ``x/`` → ``x.truth/``.

    Only a ``.bag`` suffix is taken off: a ROS2 bag folder ``visit.v2`` has ``visit.v2.truth``.
    """
    p = Path(bag_path)
    name = p.name[: -len(".bag")] if p.name.endswith(".bag") else p.name
    return p.with_name(name + TRUTH_SUFFIX)


def is_truth_folder(path: Path | str, /) -> bool:
    """Whether ``path`` is a truth folder (its scenario and walker trajectories are there)."""
    p = Path(path)
    return (p / SCENARIO_FILE).is_file() and (p / TRAJECTORIES_FILE).is_file()


def start_stamp_ns(folder: Path | str, /) -> int | None:
    """The header stamp of a truth's time 0 (``scenario.json``'s ``start_stamp_ns``).

    None when the scenario does not record it.

    Raises
    ------
    InputError
        ``scenario.json`` unreadable, not an object, or the stamp not a finite number.
    """
    from gaitlab.io.atomic import read_json_object

    path = Path(folder) / SCENARIO_FILE
    value = read_json_object(path).get("start_stamp_ns")
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise InputError(f"{path}: start_stamp_ns {value!r} is not a time stamp in ns")
    return int(value)


def _kp(name: str) -> int:
    return KEYPOINT_INDEX[name]


def knee_flexion_deg(keypoints_m: np.ndarray, side: str, /) -> np.ndarray:
    """Knee flexion angle per frame (see the module definitions), degrees, shape (n,)."""
    pre = _prefix(side)
    kp = np.asarray(keypoints_m, dtype=np.float64)
    thigh = kp[:, _kp(pre + "knee")] - kp[:, _kp(pre + "hip")]
    shank = kp[:, _kp(pre + "ankle")] - kp[:, _kp(pre + "knee")]
    dot = np.einsum("ij,ij->i", thigh, shank)
    norms = np.sqrt(np.einsum("ij,ij->i", thigh, thigh) * np.einsum("ij,ij->i", shank, shank))
    cos = dot / norms
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def thigh_inclination_deg(keypoints_m: np.ndarray, side: str, /) -> np.ndarray:
    """Sagittal thigh angle from the downward vertical, forward positive, degrees, shape (n,)."""
    pre = _prefix(side)
    kp = np.asarray(keypoints_m, dtype=np.float64)
    d = kp[:, _kp(pre + "knee")] - kp[:, _kp(pre + "hip")]
    return np.degrees(np.arctan2(d[:, 0], -d[:, 2]))


def ankle_dorsiflexion_deg(keypoints_m: np.ndarray, side: str, /) -> np.ndarray:
    """Sagittal foot-against-shank angle, dorsiflexion positive, degrees, shape (n,)."""
    pre = _prefix(side)
    kp = np.asarray(keypoints_m, dtype=np.float64)
    shank = kp[:, _kp(pre + "ankle")] - kp[:, _kp(pre + "knee")]
    foot = kp[:, _kp(pre + "toe")] - kp[:, _kp(pre + "ankle")]
    return np.degrees(np.arctan2(foot[:, 2], foot[:, 0]) - np.arctan2(shank[:, 0], -shank[:, 2]))


def trunk_inclination_deg(keypoints_m: np.ndarray, /) -> np.ndarray:
    """Pelvis→neck inclination, shape (n, 2): sagittal (forward +), frontal (left +), degrees."""
    kp = np.asarray(keypoints_m, dtype=np.float64)
    d = kp[:, _kp("neck")] - kp[:, _kp("pelvis")]
    return np.degrees(np.stack([np.arctan2(d[:, 0], d[:, 2]), np.arctan2(d[:, 1], d[:, 2])], -1))


def _prefix(side: str) -> str:
    if side not in SIDES:
        raise InputError(f"side must be one of {', '.join(SIDES)}, got {side!r}")
    return "l_" if side == "left" else "r_"


def _to_world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    return np.stack(
        [
            pose[:, 0] + c * points[:, 0] - s * points[:, 1],
            pose[:, 1] + s * points[:, 0] + c * points[:, 1],
        ],
        axis=-1,
    )


def cycles_table(
    events: pd.DataFrame,
    /,
    *,
    time_s: np.ndarray,
    keypoints_walker_m: np.ndarray,
    sample: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
) -> pd.DataFrame:
    """The true cycles of a motion from its events and keypoints (module definitions).

    Parameters
    ----------
    events : DataFrame
        The motion's events (``time_s, side, kind``), every heel strike and toe off it contains.
    time_s : ndarray, shape (n,)
        Dense sample times, s.
    keypoints_walker_m : ndarray, shape (n, 19, 3)
        Dense keypoints in the walker frame, m (for the angle summaries).
    sample : callable
        ``sample(times) -> (keypoints (m, 19, 3), walker_pose_world (m, 3))``: the motion's own
        keypoints and walker pose at exactly the given event times.

    Returns
    -------
    DataFrame
        One row per complete cycle, columns :data:`CYCLE_COLUMNS`, ordered by start time.
    """
    hs: dict[str, np.ndarray] = {
        s: np.sort(
            events.loc[(events.side == s) & (events.kind == "heel_strike"), "time_s"].to_numpy()
        )
        for s in SIDES
    }
    to: dict[str, np.ndarray] = {
        s: np.sort(events.loc[(events.side == s) & (events.kind == "toe_off"), "time_s"].to_numpy())
        for s in SIDES
    }
    knee: dict[str, np.ndarray] = {s: knee_flexion_deg(keypoints_walker_m, s) for s in SIDES}
    hip: dict[str, np.ndarray] = {s: thigh_inclination_deg(keypoints_walker_m, s) for s in SIDES}
    ankle: dict[str, np.ndarray] = {s: ankle_dorsiflexion_deg(keypoints_walker_m, s) for s in SIDES}
    trunk = trunk_inclination_deg(keypoints_walker_m)

    found: list[tuple[str, float, float, float, float, float]] = []
    for side in SIDES:
        other = "right" if side == "left" else "left"
        intervals = _stance_intervals(hs[other], to[other])
        ends = np.array([hi for _, hi in intervals])
        starts = hs[side]
        for k in range(len(starts) - 1):
            a, b = float(starts[k]), float(starts[k + 1])
            toe = to[side][(to[side] > a) & (to[side] < b)]
            contra = hs[other][hs[other] < b]
            if len(toe) != 1 or len(contra) == 0 or contra[-1] <= a:
                continue
            c = float(toe[0])
            first = max(int(np.searchsorted(ends, a)) - 1, 0)
            dsup = sum(
                max(0.0, min(c, hi, b) - max(a, lo)) for lo, hi in intervals[first : first + 4]
            )
            found.append((side, a, b, c, float(contra[-1]), dsup))
    if not found:
        return _typed(pd.DataFrame(columns=list(CYCLE_COLUMNS)))

    side_arr = np.array([f[0] for f in found])
    t0, t1, t_to, t_c, ds = (np.array([f[i] for f in found]) for i in range(1, 6))
    left = side_arr == "left"
    kp, pose = sample(np.concatenate([t0, t1]))
    n = len(found)
    kp0, kp1, pose0, pose1 = kp[:n], kp[n:], pose[:n], pose[n:]
    li, ri = _kp("l_ankle"), _kp("r_ankle")
    heel_i1 = np.where(left[:, None], kp1[:, li], kp1[:, ri])
    heel_c1 = np.where(left[:, None], kp1[:, ri], kp1[:, li])
    heel_i0 = np.where(left[:, None], kp0[:, li], kp0[:, ri])
    stride_len = np.linalg.norm(_to_world(heel_i1, pose1) - _to_world(heel_i0, pose0), axis=-1)
    stride = t1 - t0

    # angle summaries over the dense samples with start ≤ t ≤ end
    lo = np.atleast_1d(np.searchsorted(time_s, t0 - 1e-9, side="left"))
    hi = np.atleast_1d(np.searchsorted(time_s, t1 + 1e-9, side="right"))
    knee_max = np.empty(n)
    knee_min = np.empty(n)
    hip_rom = np.empty(n)
    ankle_rom = np.empty(n)
    trunk_mean = np.empty((n, 2))
    for i in range(n):
        sl = slice(int(lo[i]), int(hi[i]))
        kn = knee[str(side_arr[i])][sl]
        hp = hip[str(side_arr[i])][sl]
        knee_max[i], knee_min[i] = kn.max(), kn.min()
        hip_rom[i] = hp.max() - hp.min()
        an = ankle[str(side_arr[i])][sl]
        ankle_rom[i] = an.max() - an.min()
        trunk_mean[i] = trunk[sl].mean(axis=0)
    table = pd.DataFrame(
        {
            "side": side_arr,
            "cycle": np.zeros(n, dtype=np.int64),
            "start_s": t0,
            "end_s": t1,
            "toe_off_s": t_to,
            "stride_time_s": stride,
            "step_time_s": t1 - t_c,
            "cadence_steps_per_min": 120.0 / stride,
            "stance_pct": 100.0 * (t_to - t0) / stride,
            "swing_pct": 100.0 * (t1 - t_to) / stride,
            "double_support_pct": 100.0 * ds / stride,
            "step_length_m": heel_i1[:, 0] - heel_c1[:, 0],
            "stride_length_m": stride_len,
            "step_width_m": np.abs(heel_i1[:, 1] - heel_c1[:, 1]),
            "speed_m_s": stride_len / stride,
            "knee_rom_deg": knee_max - knee_min,
            "knee_flexion_max_deg": knee_max,
            "thigh_rom_deg": hip_rom,
            "ankle_rom_deg": ankle_rom,
            "trunk_inclination_sagittal_deg": trunk_mean[:, 0],
            "trunk_inclination_frontal_deg": trunk_mean[:, 1],
        }
    )
    table = table.sort_values("start_s", kind="stable").reset_index(drop=True)
    table["cycle"] = table.groupby("side").cumcount()
    return _typed(table)


def _typed(table: pd.DataFrame) -> pd.DataFrame:
    numeric = [c for c in CYCLE_COLUMNS if c not in ("side", "cycle")]
    table[numeric] = table[numeric].astype(np.float64)
    table["cycle"] = table["cycle"].astype(np.int64)
    table["side"] = table["side"].astype(str)
    return table[list(CYCLE_COLUMNS)]


def _stance_intervals(hs: np.ndarray, to: np.ndarray) -> list[tuple[float, float]]:
    """Ground-contact intervals of one foot, unbounded where the events start or end in stance.

    Each toe off closes the stance that its foot's last heel strike before it opened.
    """
    out: list[tuple[float, float]] = []
    for end in to:
        before = hs[hs < end]
        out.append((float(before[-1]) if len(before) else -np.inf, float(end)))
    if len(hs) and (len(to) == 0 or hs[-1] > to[-1]):
        out.append((float(hs[-1]), np.inf))
    return out


# --- files ---------------------------------------------------------------------------------


def write_truth_tables(
    folder: Path | str, /, *, events: pd.DataFrame, cycles: pd.DataFrame
) -> None:
    """Write ``events.csv`` and ``cycles.csv`` into ``folder``, each atomically.

    Parameters
    ----------
    folder : Path
        An existing folder (the session's ``OUT.truth/`` being assembled).
    events : DataFrame
        Columns ``time_s, side, kind``.
    cycles : DataFrame
        Columns :data:`CYCLE_COLUMNS`.
    """
    folder = Path(folder)
    missing = [c for c in EVENT_COLUMNS if c not in events]
    if missing:
        raise InputError(f"events table lacks columns {', '.join(missing)}")
    missing = [c for c in CYCLE_COLUMNS if c not in cycles]
    if missing:
        raise InputError(f"cycles table lacks columns {', '.join(missing)}")
    write_text_atomic(
        folder / EVENTS_FILE, events[list(EVENT_COLUMNS)].to_csv(index=False, float_format="%.6f")
    )
    write_text_atomic(
        folder / CYCLES_FILE, cycles[list(CYCLE_COLUMNS)].to_csv(index=False, float_format="%.6f")
    )


def read_events_csv(path: Path | str, /) -> pd.DataFrame:
    """Read an events table (``time_s, side, kind``) written by :func:`write_truth_tables`."""
    table = _read_csv(path, EVENT_COLUMNS)
    try:
        rows = [
            (float(t), str(s), str(k))
            for t, s, k in zip(table["time_s"], table["side"], table["kind"], strict=True)
        ]
    except ValueError as err:
        raise InputError(f"{path}: time_s must be numbers ({err})") from err
    try:
        return events_table(rows)
    except InputError as err:
        raise InputError(f"{path}: {err}") from err


def read_cycles_csv(path: Path | str, /) -> pd.DataFrame:
    """Read a true cycles table written by :func:`write_truth_tables`."""
    table = _read_csv(path, CYCLE_COLUMNS)
    bad = sorted(set(table["side"].astype(str)) - set(SIDES))
    if bad:
        raise InputError(f"{path}: side must be left or right, got {bad[0]!r}")
    numeric = [c for c in CYCLE_COLUMNS if c not in ("side", "cycle")]
    try:
        table[numeric] = table[numeric].astype(np.float64)
        table["cycle"] = table["cycle"].astype(np.int64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{path}: non-numeric cycle values ({err})") from err
    table["side"] = table["side"].astype(str)
    return table[list(CYCLE_COLUMNS)]


def _read_csv(path: Path | str, columns: tuple[str, ...]) -> pd.DataFrame:
    path = Path(path)
    try:
        table = pd.read_csv(path)
    except FileNotFoundError as err:
        raise InputError(f"truth table {path} does not exist") from err
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise InputError(f"{path} is not a readable CSV table: {err}") from err
    if "thigh_rom_deg" in columns and "thigh_rom_deg" not in table and "hip_rom_deg" in table:
        # a truth written before the thigh angle had its own name called it the hip's
        table = table.rename(columns={"hip_rom_deg": "thigh_rom_deg"})
    if "ankle_rom_deg" in columns and "ankle_rom_deg" not in table:
        table["ankle_rom_deg"] = np.nan  # a truth written before the ankle had one
    missing = [c for c in columns if c not in table]
    if missing:
        raise InputError(
            f"{path} lacks columns {', '.join(missing)} (expected {', '.join(columns)})"
        )
    return table
