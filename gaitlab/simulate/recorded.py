"""Motion driven by a recorded file (C3D / TRC markers or BVH joints), not the parametric gait.

Pipeline (:func:`recorded_motion`)
----------------------------------
1. **Read and map.** C3D, OpenSim TRC or BVH through :func:`gaitlab.gait.motion.read_motion`: the
   marker set or BVH joint naming is recognised from the labels (``gaitlab/data/markersets.toml``)
   and the joint centres built by its method; ``c3d_mapping`` (marker files) or ``bvh_mapping``
   overrides it keypoint by keypoint (:mod:`gaitlab.mocap.mapping`). A foot without a heel marker
   (every BVH) has no heel keypoint; the simulated body's heel is the calcaneus of its shoe,
   placed from the ankle, toe and knee. BVH units and vertical come from the file's rest-pose
   leg unless ``bvh_scale_m`` / ``bvh_up_axis`` are given; a BVH whose rest pose lies down and
   whose root's rotation stands it up is turned by its posed body
   (:func:`gaitlab.gait.motion.bvh_trial`). Short gaps (NaN) are interpolated linearly. A body that
   is not upright after that (its pelvis above its ankles by less than 0.6 leg lengths: lying,
   crawling, or a wrong ``--bvh-up``) is refused rather than replayed lying on the floor.
2. **Events.** The file's own labelled events when it has heel strikes on both sides (C3D);
   otherwise they are detected from the foot trajectories after Zeni et al. 2008 (Gait Posture
   27:710): heel strike at each maximum of the heel's position ahead of the pelvis along the
   progression, toe off at each minimum of the toe's, refined to sub-frame times by a parabola.
3. **Progression removed.** The subject's mean progression is fitted on the pelvis: the line
   through its horizontal positions at the start and end of the loop segment (or, when the
   recording is long enough not to loop, the least-squares line over the whole recording). The
   keypoints are rotated so that progression is +x and the fitted progression is subtracted, so
   the pelvis stays on average ``walker_distance_m`` behind the posture camera on the walker's
   centre line; the walker moves instead along a straight line at the recorded speed
   (``walker_pose_world``; cornering is not applied to recorded motion). Heights are kept (the
   lab floor is z = 0), raised only if a foot point lies below the floor.
4. **Loop or clip.** A recording shorter than the scenario is looped over whole cycles: from
   the first to the last heel strike of the side with the most cycles. The small mismatch of
   each keypoint between the loop's end and start is spread linearly over the loop, so the
   motion is continuous (its stance feet then drift by that mismatch per loop, typically a few
   mm). A longer recording is clipped to the scenario's duration.
5. **Missing keypoints.** A lower-body file has no trunk or arms: the trunk is then built from
   the pelvis leaning forward 12° (walker posture) with the scenario subject's proportions, and
   the arms reach for the walker's handles as in the parametric body. Recorded arms are kept.

The truth of a recorded motion is the recording itself: its events (labelled or detected) and
the per-cycle values of :mod:`gaitlab.simulate.truth` evaluated on its keypoints. The subject's
dimensions (:class:`Anthropometry`) take the height implied by the recorded leg length.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.signal import find_peaks

from gaitlab.errors import InputError, MotionFileError
from gaitlab.simulate.anthropometry import BMI_RANGE, Anthropometry, anthropometry, calcaneus_m
from gaitlab.simulate.motion import (
    Motion,
    _two_link,
    _unit,
    handle_positions_walker_m,
    interpolate_uniform,
)
from gaitlab.simulate.scenario import Scenario
from gaitlab.simulate.truth import cycles_table
from gaitlab.skeleton import KEYPOINT_INDEX, KEYPOINTS, N_KEYPOINTS, SIDES, events_table

logger = logging.getLogger(__name__)

K = KEYPOINT_INDEX

_RNG_STREAM_MASS = 101
_UPPER_LEAN_DEG = 12.0


# --- reading -------------------------------------------------------------------------------


def bvh_keypoints(
    path: Path | str,
    /,
    *,
    mapping: Mapping[str, Any] | None = None,
    scale_m: float | None = None,
    up_axis: str | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, str]]:
    """Read a BVH file and map its joints onto the keypoints.

    Parameters
    ----------
    path : Path or str
        The BVH file, of a joint naming of ``gaitlab/data/markersets.toml`` (CMU MotionBuilder
        and 3ds Max, Mixamo, Xsens MVN, Unity humanoid, Rokoko / Blender) or any with ``mapping``.
    mapping : mapping, optional
        Keypoint → a joint name, an expression or alternatives (:mod:`gaitlab.mocap.mapping`).
    scale_m : float, optional
        Metres per file unit; from the rest-pose leg when not given.
    up_axis : str, optional
        ``'x'``, ``'y'`` or ``'z'``: the file's vertical; from the rest-pose leg when not given.

    Returns
    -------
    time_s : ndarray, shape (n,)
    keypoints_m : ndarray, shape (n, 19, 3)
        Z-up lab frame, m; NaN for keypoints without a joint (the heels: BVH has none).
    sources : dict
        Keypoint → the joint(s) it was taken from.
    """
    from gaitlab.gait.motion import read_motion

    try:
        motion = read_motion(path, mapping=mapping, bvh_scale_m=scale_m, bvh_up_axis=up_axis)
    except MotionFileError as err:
        raise MotionFileError(
            str(err).replace(
                "cannot map the markers onto gaitlab's keypoints", "no BVH joints for keypoints"
            )
        ) from err
    sources = {k: "; ".join(v) for k, v in motion.info["sources"].items()}
    return motion.time_s, motion.keypoints_m, sources


def _with_simulated_heels(kp: np.ndarray, /) -> np.ndarray:
    """The keypoints with the simulated body's calcaneus as the heels (the rendered shoe's).

    The body is drawn around the recording's ankles and toes; its heel is where the simulated
    shoe puts it (:func:`~gaitlab.simulate.anthropometry.calcaneus_m`), not a heel marker's
    place on the recorded subject, so that the truth describes the rendered body.
    """
    out = kp.copy()
    for p in ("l_", "r_"):
        out[:, K[p + "heel"]] = calcaneus_m(
            out[:, K[p + "ankle"]], out[:, K[p + "toe"]], out[:, K[p + "knee"]]
        )
    return out


def _fill_gaps(kp: np.ndarray, time_s: np.ndarray, source: str) -> np.ndarray:
    """Interpolate NaN gaps over time per keypoint (edges take the nearest value)."""
    out = kp.copy()
    for j in range(N_KEYPOINTS):
        bad = np.isnan(out[:, j]).any(axis=1)
        if bad.all() or not bad.any():
            continue
        good = ~bad
        if good.sum() < 2:
            raise MotionFileError(f"{source}: keypoint {KEYPOINTS[j]} is present in < 2 frames")
        for a in range(3):
            out[bad, j, a] = np.interp(time_s[bad], time_s[good], out[good, j, a])
    return out


# --- events --------------------------------------------------------------------------------


def detect_events(time_s: np.ndarray, keypoints_m: np.ndarray, /) -> pd.DataFrame:
    """Gait events from foot trajectories (Zeni et al. 2008, coordinate-based).

    Parameters
    ----------
    time_s : ndarray, shape (n,)
        Uniform frame times, s.
    keypoints_m : ndarray, shape (n, 19, 3)
        Keypoints with the progression along +x (any origin), m.

    Returns
    -------
    DataFrame
        Events table; heel strike at maxima of ``ankle_x − pelvis_x``, toe off at minima of
        ``toe_x − pelvis_x``, sub-frame by parabolic interpolation.
    """
    dt = float(np.median(np.diff(time_s)))
    rows: list[tuple[float, str, str]] = []
    for side in SIDES:
        pre = "l_" if side == "left" else "r_"
        for part, kind, sign in (("ankle", "heel_strike", 1.0), ("toe", "toe_off", -1.0)):
            sig = sign * (keypoints_m[:, K[pre + part], 0] - keypoints_m[:, K["pelvis"], 0])
            peaks, _ = find_peaks(sig, distance=max(1, int(0.35 / dt)), prominence=0.05)
            for p in peaks:
                if 0 < p < len(sig) - 1:
                    y0, y1, y2 = sig[p - 1], sig[p], sig[p + 1]
                    den = y0 - 2 * y1 + y2
                    frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
                    rows.append((float(time_s[p] + np.clip(frac, -0.5, 0.5) * dt), side, kind))
    return events_table(rows)


def _has_events(events: pd.DataFrame | None) -> bool:
    if events is None or events.empty:
        return False
    strikes = events[events.kind == "heel_strike"]
    return all((strikes.side == s).any() for s in SIDES) and (events.kind == "toe_off").any()


# --- the motion ----------------------------------------------------------------------------


def _progression(pelvis_xy: np.ndarray, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares line through the pelvis: (origin at time 0, velocity), each shape (2,)."""
    a = np.stack([np.ones_like(time_s), time_s], axis=1)
    coef, *_ = np.linalg.lstsq(a, pelvis_xy, rcond=None)
    return coef[0], coef[1]


def _synthesize_upper_body(kp: np.ndarray, body: Anthropometry) -> np.ndarray:
    """Trunk (12° forward lean) and arms reaching the handles, walker frame, where missing."""
    out = kp.copy()
    n = len(kp)
    pelvis = kp[:, K["pelvis"]]
    missing = [name for name in KEYPOINTS if np.isnan(kp[:, K[name]]).all()]
    if not missing:
        return out
    if "neck" in missing:
        lean = math.radians(_UPPER_LEAN_DEG)
        out[:, K["neck"]] = pelvis + body.trunk_m * np.array([math.sin(lean), 0, math.cos(lean)])
    neck = out[:, K["neck"]]
    if "mid_spine" in missing:
        out[:, K["mid_spine"]] = 0.5 * (pelvis + neck)
    axis = _unit(neck - pelvis)
    hips = kp[:, K["l_hip"]] - kp[:, K["r_hip"]]
    lateral = _unit(hips - np.sum(hips * axis, axis=1, keepdims=True) * axis)
    handles = handle_positions_walker_m(body.height_m)
    for i, side in enumerate(SIDES):
        pre = "l_" if side == "left" else "r_"
        sgn = 1.0 if side == "left" else -1.0
        if pre + "shoulder" in missing:
            out[:, K[pre + "shoulder"]] = neck + sgn * 0.5 * body.shoulder_width_m * lateral
        if pre + "elbow" in missing or pre + "wrist" in missing:
            shoulder = out[:, K[pre + "shoulder"]]
            wrist = np.broadcast_to(handles[i] + np.array([-0.02, 0.0, 0.03]), (n, 3)).copy()
            pole = np.broadcast_to(_unit(np.array([-0.6, 0.5 * sgn, -0.6])), (n, 3))
            elbow, wrist = _two_link(
                shoulder, wrist, np.asarray(pole), body.upper_arm_m, body.forearm_m
            )
            out[:, K[pre + "elbow"]] = elbow
            out[:, K[pre + "wrist"]] = wrist
    return out


def recorded_motion(
    scenario: Scenario,
    /,
    *,
    rate_hz: float = 300.0,
    c3d_mapping: Mapping[str, Any] | None = None,
    bvh_mapping: Mapping[str, Any] | None = None,
    bvh_scale_m: float | None = None,
    bvh_up_axis: str | None = None,
) -> Motion:
    """The motion of ``scenario.motion_file`` (C3D, TRC or BVH) behind the walker.

    Parameters
    ----------
    scenario : Scenario
        ``motion_file`` must be set; ``duration_s``, ``walker_distance_m``, ``mass_kg``,
        ``body_width`` and ``seed`` are used. Speed, height, impairments and variability come
        from the recording; ``path`` must be ``straight``.
    rate_hz : float
        Dense output rate, Hz.
    c3d_mapping, bvh_mapping : mapping, optional
        A user's mapping for a marker file (C3D, TRC) / a BVH file: keypoint → marker or joint
        name, expression or alternatives (:mod:`gaitlab.mocap.mapping`); by default the file
        ``scenario.motion_markers`` names.
    bvh_scale_m : float, optional
        Metres per BVH unit (from the file's rest-pose leg when not given).
    bvh_up_axis : str, optional
        Vertical axis of a BVH file, ``'x'``, ``'y'`` or ``'z'`` (from the file when not given).

    Returns
    -------
    Motion
        With ``source`` the file path and the recording's own events and per-cycle truth.

    Raises
    ------
    InputError
        For a missing motion file, an unknown extension, a cornering path, or a recorded body
        that is not upright (its pelvis above its ankles by less than 0.6 leg lengths).
    MotionFileError
        When the file cannot be read or mapped, has no gait cycle, or does not progress.
    """
    if scenario.motion_file is None:
        raise InputError("recorded_motion needs scenario.motion_file (a .c3d, .trc or .bvh file)")
    path = Path(scenario.motion_file)
    if scenario.motion_markers is not None and c3d_mapping is None and bvh_mapping is None:
        from gaitlab.mocap.mapping import read_mapping_file

        c3d_mapping = bvh_mapping = read_mapping_file(scenario.motion_markers)
    if scenario.path != "straight":
        raise InputError(
            f"path {scenario.path!r} is not available with a recorded motion ({path.name}): "
            "recorded walks are replayed on a straight path"
        )
    time_s, kp, labelled = _read_motion_file(
        path,
        c3d_mapping=c3d_mapping,
        bvh_mapping=bvh_mapping,
        bvh_scale_m=bvh_scale_m,
        bvh_up_axis=bvh_up_axis,
    )
    kp = _face_progression(kp, time_s, source=str(path))
    events, source_events = _recording_events(labelled, time_s, kp, source=str(path))
    segment = _choose_segment(events, time_s, duration_s=scenario.duration_s, source=str(path))
    rel, speed_m_s = _walker_relative(kp, time_s, segment, walker_distance_m=scenario.distance_m)
    out_t, src_t, dense = _resample(
        rel, time_s, segment, duration_s=scenario.duration_s, rate_hz=rate_hz
    )
    out_events = _segment_events(events, segment, duration_s=scenario.duration_s)
    body = _subject(dense, scenario)
    dense = _with_simulated_heels(_synthesize_upper_body(dense, body))
    n = len(out_t)
    pose = np.stack([speed_m_s * out_t, np.zeros(n), np.zeros(n)], axis=-1)
    twist = np.stack([np.full(n, speed_m_s), np.zeros(n), np.zeros(n)], axis=-1)

    def sample(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return interpolate_uniform(out_t, dense, t), interpolate_uniform(out_t, pose, t)

    cycles = cycles_table(out_events, time_s=out_t, keypoints_walker_m=dense, sample=sample)
    logger.info(
        "%s: %.2f m/s, %s loop of %.2f s, events %s, height %.2f m",
        path.name,
        speed_m_s,
        "a" if segment.loop else "no",
        segment.length_s,
        source_events,
        body.height_m,
    )
    return Motion(
        rate_hz=(n - 1) / scenario.duration_s,
        time_s=out_t,
        keypoints_walker_m=dense,
        events=out_events,
        cycles=cycles,
        walker_pose_world=pose,
        walker_twist=twist,
        anthropometry=body,
        source=str(path),
        source_time_s=src_t,
    )


@dataclass(frozen=True)
class _Segment:
    """The part of the recording that is replayed: looped over whole cycles, or clipped."""

    start_s: float
    end_s: float
    loop: bool

    @property
    def length_s(self) -> float:
        return self.end_s - self.start_s


def _read_motion_file(
    path: Path,
    /,
    *,
    c3d_mapping: Mapping[str, Any] | None,
    bvh_mapping: Mapping[str, Any] | None,
    bvh_scale_m: float | None,
    bvh_up_axis: str | None,
) -> tuple[np.ndarray, np.ndarray, pd.DataFrame | None]:
    """Read and map a C3D, TRC or BVH file (module notes, 1).

    Returns the frame times (n,), the gap-filled keypoints (n, 19, 3) in the lab frame (m) and
    the file's labelled events (C3D) or ``None`` (TRC, BVH).
    """
    from gaitlab.gait.motion import read_motion

    suffix = path.suffix.lower()
    mapping = bvh_mapping if suffix == ".bvh" else c3d_mapping
    motion = read_motion(path, mapping=mapping, bvh_scale_m=bvh_scale_m, bvh_up_axis=bvh_up_axis)
    time_s, kp = motion.time_s, motion.keypoints_m
    events: pd.DataFrame | None = motion.events if len(motion.events) else None
    if len(time_s) < 10:
        raise MotionFileError(f"{path}: {len(time_s)} frames are too few for a gait cycle")
    kp = _fill_gaps(np.asarray(kp, dtype=np.float64), time_s, str(path))
    _require_upright(kp, source=path, given_up=bvh_up_axis if suffix == ".bvh" else None)
    return time_s, kp, events


def _require_upright(kp: np.ndarray, /, *, source: Path, given_up: str | None) -> None:
    """Refuse a recording whose posed body does not stand along Z (module notes, 1).

    The simulator keeps the recorded heights, so a body lying along the floor would be replayed
    lying (its pelvis a few cm up) without a word; a walk has its pelvis above its ankles by most
    of a leg (:data:`gaitlab.gait.motion.UPRIGHT_LEG_FRACTION` of hip-to-knee plus knee-to-ankle).

    Raises
    ------
    InputError
        One line: the file, the pelvis height above the ankles against the leg length, what is
        expected.
    """
    from gaitlab.gait.motion import UPRIGHT_LEG_FRACTION

    legs = []
    for p in ("l_", "r_"):
        thigh = np.linalg.norm(kp[:, K[p + "knee"]] - kp[:, K[p + "hip"]], axis=1)
        shank = np.linalg.norm(kp[:, K[p + "ankle"]] - kp[:, K[p + "knee"]], axis=1)
        legs.append(float(np.nanmedian(thigh) + np.nanmedian(shank)))
    with warnings.catch_warnings():  # all-NaN legs are the error below, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        leg_m = float(np.nanmean(legs))
        ankles_z = 0.5 * (kp[:, K["l_ankle"], 2] + kp[:, K["r_ankle"], 2])
        height_m = float(np.nanmedian(kp[:, K["pelvis"], 2] - ankles_z))
    if not (np.isfinite(leg_m) and leg_m > 0 and np.isfinite(height_m)):
        raise InputError(
            f"motion file {source}: no leg to stand the body on (hips, knees, ankles and the "
            "pelvis are never all seen); expected a walking trial with its legs"
        )
    if height_m >= UPRIGHT_LEG_FRACTION * leg_m:
        return
    hint = (
        f"the vertical given (--bvh-up {given_up}) is not the body's"
        if given_up
        else "check the file's vertical (--bvh-up for a BVH) or give a walking trial"
    )
    raise InputError(
        f"motion file {source}: the recorded body is not upright: its pelvis is {height_m:.2f} m "
        f"above its ankles along the vertical, {height_m / leg_m:.2f} of its leg length "
        f"({leg_m:.2f} m); expected a standing or walking body, at least "
        f"{UPRIGHT_LEG_FRACTION:g} leg lengths; {hint}"
    )


def _face_progression(kp: np.ndarray, time_s: np.ndarray, /, *, source: str) -> np.ndarray:
    """Keypoints rotated about the vertical so that the walk heads along +x.

    The heading is that of the least-squares line through the whole recording's pelvis.
    """
    _, velocity = _progression(kp[:, K["pelvis"], :2], time_s)
    speed = float(np.linalg.norm(velocity))
    if speed < 0.1:
        raise MotionFileError(
            f"{source}: the pelvis progresses at {speed:.2f} m/s; an overground walk is needed "
            "(≥ 0.1 m/s), not a treadmill or standing trial"
        )
    return kp @ _yaw_rotation(math.atan2(velocity[1], velocity[0])).T


def _yaw_rotation(heading: float) -> np.ndarray:
    """The 3×3 rotation that takes the horizontal direction ``heading`` (rad) onto +x."""
    c, s = math.cos(heading), math.sin(heading)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def _recording_events(
    labelled: pd.DataFrame | None, time_s: np.ndarray, kp: np.ndarray, /, *, source: str
) -> tuple[pd.DataFrame, str]:
    """The file's labelled events when complete, else detected; and which (module notes, 2)."""
    if _has_events(labelled):
        assert labelled is not None
        events, how = labelled, "labelled in the file"
    else:
        events, how = detect_events(time_s, kp), "detected (Zeni 2008)"
    if not _has_events(events):
        raise MotionFileError(f"{source}: no gait cycle found (heel strikes on both sides needed)")
    return events, how


def _choose_segment(
    events: pd.DataFrame, time_s: np.ndarray, /, *, duration_s: float, source: str
) -> _Segment:
    """The part of the recording to replay (module notes, 4).

    The scenario's duration from the start; when the recording is shorter, the first to the
    last heel strike of the side with the most cycles, looped.
    """
    if duration_s <= float(time_s[-1] - time_s[0]):
        return _Segment(float(time_s[0]), float(time_s[0]) + duration_s, loop=False)
    best = None
    for side in SIDES:
        hs = np.sort(events.loc[(events.side == side) & (events.kind == "heel_strike")].time_s)
        hs = hs[(hs >= time_s[0]) & (hs <= time_s[-1])]
        if len(hs) >= 2 and (best is None or (len(hs), hs[-1] - hs[0]) > best[0]):
            best = ((len(hs), hs[-1] - hs[0]), float(hs[0]), float(hs[-1]))
    if best is None:
        raise MotionFileError(f"{source}: no complete gait cycle to loop over")
    return _Segment(best[1], best[2], loop=True)


def _pelvis_line(
    kp: np.ndarray, time_s: np.ndarray, segment: _Segment, /
) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal progression of the pelvis: position at time 0 and velocity, each (3,), m.

    Through the pelvis at the loop's ends, so a loop closes; the least-squares line over the
    whole recording when it is clipped.
    """
    if segment.loop:
        at = np.array([segment.start_s, segment.end_s])
        ends = interpolate_uniform(time_s, kp, at)[:, K["pelvis"]]
        v = (ends[1] - ends[0]) / segment.length_s
        o = ends[0] - v * segment.start_s
    else:
        o2, v2 = _progression(kp[:, K["pelvis"], :2], time_s)
        o, v = np.array([o2[0], o2[1], 0.0]), np.array([v2[0], v2[1], 0.0])
    o[2] = v[2] = 0.0
    return o, v


def _walker_relative(
    kp: np.ndarray, time_s: np.ndarray, segment: _Segment, /, *, walker_distance_m: float
) -> tuple[np.ndarray, float]:
    """Keypoints relative to the walker and the walker's speed (module notes, 3).

    Returns the keypoints (n, 19, 3), m, on the recording's time base, and the speed, m/s. The
    fitted progression is subtracted; the pelvis is on average ``walker_distance_m`` behind
    the posture camera on the centre line over the segment; heights are raised only if a foot
    point lies below the floor.
    """
    # align the fitted progression exactly with +x, so planted feet stay planted in the world
    _, vel = _pelvis_line(kp, time_s, segment)
    kp = kp @ _yaw_rotation(math.atan2(vel[1], vel[0])).T
    base, vel = _pelvis_line(kp, time_s, segment)
    vel[1] = 0.0
    rel = kp - (base[None, None, :] + time_s[:, None, None] * vel[None, None, :])
    in_seg = (time_s >= segment.start_s - 1e-9) & (time_s <= segment.end_s + 1e-9)
    shift = np.array(
        [
            -walker_distance_m - float(np.mean(rel[in_seg, K["pelvis"], 0])),
            -float(np.mean(rel[in_seg, K["pelvis"], 1])),
            0.0,
        ]
    )
    rel = rel + shift
    feet = rel[:, [K["l_ankle"], K["r_ankle"], K["l_toe"], K["r_toe"]], 2]
    if np.nanmin(feet) < 0.0:
        rel[..., 2] -= float(np.nanmin(feet))
    return rel, float(np.hypot(vel[0], vel[1]))


def _resample(
    rel: np.ndarray,
    time_s: np.ndarray,
    segment: _Segment,
    /,
    *,
    duration_s: float,
    rate_hz: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The dense output: its times (m,), the recording time of each (m,), the keypoints there.

    Keypoints shape (m, 19, 3); a loop's end-to-start mismatch is spread linearly over the loop
    (module notes, 4).
    """
    n = math.ceil(duration_s * rate_hz - 1e-9) + 1
    out_t = np.linspace(0.0, duration_s, n)
    seg0, seg_len = segment.start_s, segment.length_s
    if segment.loop:
        src_t = seg0 + np.mod(out_t, seg_len)
        at0 = interpolate_uniform(time_s, rel, np.array([seg0]))[0]
        at1 = interpolate_uniform(time_s, rel, np.array([segment.end_s]))[0]
        mismatch = at0 - at1
    else:
        src_t = seg0 + out_t
        mismatch = np.zeros((N_KEYPOINTS, 3))
    dt = float(np.median(np.diff(time_s)))
    dense = interpolate_uniform(time_s, rel, src_t)
    dense = dense + ((src_t - seg0) / max(seg_len, dt))[:, None, None] * mismatch[None]
    return out_t, src_t, dense


def _segment_events(
    events: pd.DataFrame, segment: _Segment, /, *, duration_s: float
) -> pd.DataFrame:
    """The segment's events on the output time base, repeated for every lap of a loop."""
    seg0, seg1, seg_len = segment.start_s, segment.end_s, segment.length_s
    laps = int(np.floor(duration_s / seg_len)) + 2 if segment.loop else 0
    rows: list[tuple[float, str, str]] = []
    for t_ev, side, kind in events[["time_s", "side", "kind"]].itertuples(index=False):
        if segment.loop:
            if not seg0 - 1e-9 <= t_ev < seg1 - 1e-9:
                continue
            for k in range(laps):
                t_out = t_ev - seg0 + k * seg_len
                if 0.0 <= t_out <= duration_s:
                    rows.append((float(t_out), str(side), str(kind)))
        elif seg0 <= t_ev <= seg1:
            rows.append((float(t_ev - seg0), str(side), str(kind)))
    return events_table(rows)


def _subject(dense: np.ndarray, scenario: Scenario, /) -> Anthropometry:
    """The subject's dimensions: height from the recorded left leg, the rest from the scenario.

    The mass is drawn from the seed when the scenario gives none.
    """
    thigh = np.linalg.norm(dense[:, K["l_knee"]] - dense[:, K["l_hip"]], axis=1)
    shank = np.linalg.norm(dense[:, K["l_ankle"]] - dense[:, K["l_knee"]], axis=1)
    height = float(np.clip((np.median(thigh) + np.median(shank)) / 0.51, 1.0, 2.3))
    mass = scenario.mass_kg
    if mass is None:
        rng = scenario.subject_rng(_RNG_STREAM_MASS)
        mass = float(rng.uniform(*BMI_RANGE)) * height**2
    return anthropometry(height, float(np.clip(mass, 20.0, 250.0)), scenario.body_width)
