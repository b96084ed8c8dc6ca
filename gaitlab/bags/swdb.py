"""A Smart Walker Database trial folder read as a session (depth only), strictly.

The public database of the paper's group (Palermo et al., PhysioNet ``multi-gait-posture``
1.0.0; layout in SMARTWALKER-DATABASE.md) stores each trial as two folders of 16-bit depth PNGs
under ``raw_data`` and, under ``processed_data`` in the same tree, the synchronisation table and
the Xsens skeleton aligned to the cameras::

    <root>/raw_data/participant03/participant03_intrinsic_calibration.json
    <root>/raw_data/participant03/participant03_extrinsic_calibration.json
    <root>/raw_data/participant03/participant03_straight_0.5/participant03_straight_0.5_corner1/
        gait_depth_registered/gait_depth_<frame>_<sec>_<frac>.png       uint16 mm, 640×480
        posture_depth_registered/posture_depth_<frame>_<sec>_<frac>.png
    <root>/processed_data/participant03/…/participant03_straight_0.5_corner1/
        synchronized_data_idx.csv     depth_posture_idx, depth_gait_idx, xsense_idx
        aligned_skeleton_3d.csv       <segment>_x/_y/_z, m, posture camera frame
        aligned_skeleton_2d_gait.csv / aligned_skeleton_2d_posture.csv   <segment>_x/_y, px

Nothing here has been checked against a real download (none can be made from these machines);
the reader is therefore strict and says what it expected wherever a folder differs. Assumptions,
each checked where the data allow:

* the ``*_idx`` columns of ``synchronized_data_idx.csv`` are the ``<frame>`` numbers in the PNG
  names (a missing number is an error naming it);
* the aligned skeleton files have one row per row of ``synchronized_data_idx.csv``;
* the 3D skeleton is in the posture camera's *optical* frame (x right, y down, z forward), so
  projecting it with the posture intrinsics gives the 2D posture file:
  :meth:`SwdbTrial.projection_error_px` measures that on a real folder;
* without ``synchronized_data_idx.csv`` the two depth streams are paired by their stamps
  (:class:`gaitlab.bags.sync.Synchronizer`).

Xsens segments map onto gaitlab's 17 pose keypoints as :data:`XSENS_TO_GAITLAB`: segment origins
are joint centres (upper arm = shoulder, forearm = elbow, hand = wrist, upper leg = hip, lower
leg = knee, foot = ankle), the toe entry is the toe point (no calcaneus: the heels stay NaN), and
``t12`` stands in for
``mid_spine`` (the thoraco-lumbar junction, the middle of the Xsens spine chain L5–L3–T12–T8).
"""

from __future__ import annotations

import logging
import re
from collections import deque
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd

from gaitlab.bags.calibration_files import load_calibration, swdb_calibration_paths
from gaitlab.bags.sync import FrameSet, Synchronizer
from gaitlab.calibration import Rig
from gaitlab.errors import CalibrationError, DatasetError, InputError
from gaitlab.io.atomic import atomic_path
from gaitlab.skeleton import (
    CAMERAS,
    GAIT_CAMERA,
    POSE_KEYPOINTS,
    POSTURE_CAMERA,
    keypoints_to_table,
    pad_pose_keypoints,
)

__all__ = [
    "XSENS_SEGMENTS",
    "XSENS_TO_GAITLAB",
    "SwdbTrial",
    "is_swdb_trial",
    "open_swdb_trial",
    "write_swdb_trial",
]

log = logging.getLogger(__name__)

XSENS_SEGMENTS: tuple[str, ...] = (
    "pelvis",
    "l5",
    "l3",
    "t12",
    "t8",
    "neck",
    "head",
    "right_shoulder",
    "right_upper_arm",
    "right_forearm",
    "right_hand",
    "left_shoulder",
    "left_upper_arm",
    "left_forearm",
    "left_hand",
    "right_upper_leg",
    "right_lower_leg",
    "right_foot",
    "right_toe",
    "left_upper_leg",
    "left_lower_leg",
    "left_foot",
    "left_toe",
)
"""The 23 Xsens segments of the skeleton files, in their column order."""

XSENS_TO_GAITLAB: dict[str, str] = {
    "pelvis": "pelvis",
    "mid_spine": "t12",
    "neck": "neck",
    "r_shoulder": "right_upper_arm",
    "r_elbow": "right_forearm",
    "r_wrist": "right_hand",
    "l_shoulder": "left_upper_arm",
    "l_elbow": "left_forearm",
    "l_wrist": "left_hand",
    "r_hip": "right_upper_leg",
    "r_knee": "right_lower_leg",
    "r_ankle": "right_foot",
    "r_toe": "right_toe",
    "l_hip": "left_upper_leg",
    "l_knee": "left_lower_leg",
    "l_ankle": "left_foot",
    "l_toe": "left_toe",
}
"""gaitlab keypoint → Xsens segment (``t12`` for ``mid_spine``: the stated choice)."""

DEPTH_FOLDERS = {POSTURE_CAMERA: "posture_depth_registered", GAIT_CAMERA: "gait_depth_registered"}
SYNC_FILE = "synchronized_data_idx.csv"
SYNC_COLUMNS = ("depth_posture_idx", "depth_gait_idx", "xsense_idx")
SKELETON_3D_FILE = "aligned_skeleton_3d.csv"
SKELETON_2D_FILES = {
    POSTURE_CAMERA: "aligned_skeleton_2d_posture.csv",
    GAIT_CAMERA: "aligned_skeleton_2d_gait.csv",
}
_PNG_RE = re.compile(r"^(posture|gait)_depth_(\d+)_(\d+)_(\d+)\.png$")
_PARTICIPANT_RE = re.compile(r"^(participant\d+)")


def is_swdb_trial(path: Path | str, /) -> bool:
    """Whether ``path`` looks like a Smart Walker Database trial folder (raw or processed)."""
    p = Path(path)
    if not p.is_dir():
        return False
    if any((p / f).is_dir() for f in DEPTH_FOLDERS.values()):
        return True
    raw = _swap_tree(p, "processed_data", "raw_data")
    return raw is not None and any((raw / f).is_dir() for f in DEPTH_FOLDERS.values())


def _swap_tree(path: Path, old: str, new: str) -> Path | None:
    parts = list(path.resolve().parts)
    if old not in parts:
        return None
    i = len(parts) - 1 - parts[::-1].index(old)
    parts[i] = new
    return Path(*parts)


def _stamp_ns(sec: str, frac: str) -> int:
    return int(sec) * 1_000_000_000 + int((frac + "000000000")[:9])


@dataclass(frozen=True)
class _DepthFrame:
    frame: int
    stamp_ns: int
    path: Path


def _read_csv(path: Path, what: str) -> pd.DataFrame:
    try:
        with open(path, encoding="utf-8") as fh:
            head = fh.readline()
    except FileNotFoundError as err:
        raise DatasetError(f"{what} {path} does not exist") from err
    except (OSError, UnicodeDecodeError) as err:
        raise DatasetError(f"cannot read {what} {path}: {err}") from err
    sep = ";" if head.count(";") > head.count(",") else ","
    try:
        table = pd.read_csv(path, sep=sep)
    except (ValueError, pd.errors.ParserError) as err:
        raise DatasetError(f"{what} {path} is not a readable CSV table: {err}") from err
    table.columns = [str(c).strip() for c in table.columns]
    return table


class SwdbTrial:
    """One Smart Walker Database trial: depth frame sets, calibration and the Xsens skeleton.

    Parameters
    ----------
    path : Path or str
        The trial folder under ``raw_data`` (with the depth folders) or under
        ``processed_data`` (the other is found by swapping that path component).
    calibration : Path or sequence of Path, optional
        Calibration file(s) (:func:`gaitlab.bags.calibration_files.load_calibration`); the
        participant's intrinsic/extrinsic files beside the trial when not given.
    processed : Path, optional
        The processed trial folder, when it is not at the mirrored place.

    Attributes
    ----------
    rig : Rig
        Calibration (posture camera at the documented default mounting, see
        :data:`gaitlab.bags.calibration_files.SWDB_POSTURE_MOUNT`).
    frames : dict of str to list
        The depth PNGs found per camera, by frame number.
    sync : DataFrame
        Rows of frame sets: ``depth_posture_idx``, ``depth_gait_idx`` (and ``xsense_idx``).
    """

    def __init__(
        self,
        path: Path | str,
        /,
        *,
        calibration: Path | str | Sequence[Path | str] | None = None,
        processed: Path | str | None = None,
    ) -> None:
        p = Path(path)
        if not p.is_dir():
            raise DatasetError(f"Smart Walker Database trial {p} is not a folder")
        raw = p
        if not any((p / f).is_dir() for f in DEPTH_FOLDERS.values()):
            swapped = _swap_tree(p, "processed_data", "raw_data")
            if swapped is None or not swapped.is_dir():
                raise DatasetError(
                    f"{p} is not a Smart Walker Database trial: expected the folders "
                    f"{' and '.join(DEPTH_FOLDERS.values())} in it (or, for a processed_data "
                    "folder, in its raw_data mirror)"
                )
            raw = swapped
        self.path = raw
        self.name = raw.name
        if processed is not None:
            self.processed: Path | None = Path(processed)
        elif (raw / SYNC_FILE).is_file():
            self.processed = raw
        else:
            self.processed = _swap_tree(raw, "raw_data", "processed_data")
            if self.processed is not None and not self.processed.is_dir():
                self.processed = None
        m = _PARTICIPANT_RE.match(raw.name)
        self.participant = m.group(1) if m else None
        self.frames = {cam: self._scan(cam) for cam in CAMERAS}
        self._by_frame = {cam: {f.frame: f for f in fr} for cam, fr in self.frames.items()}
        self.rig = self._calibration(calibration)
        self.sync = self._read_sync()
        self.time_ns = np.array(
            [
                self._by_frame[POSTURE_CAMERA][int(i)].stamp_ns
                for i in self.sync["depth_posture_idx"]
            ],
            dtype=np.int64,
        )

    # --- structure ---------------------------------------------------------------------------

    def _scan(self, cam: str) -> list[_DepthFrame]:
        folder = self.path / DEPTH_FOLDERS[cam]
        if not folder.is_dir():
            raise DatasetError(
                f"{self.path} lacks the folder {DEPTH_FOLDERS[cam]} "
                f"(a trial holds {' and '.join(DEPTH_FOLDERS.values())})"
            )
        out = []
        bad = []
        prefix = cam.removesuffix("_camera")
        for f in folder.iterdir():
            m = _PNG_RE.match(f.name)
            if m is None or m.group(1) != prefix:
                if f.suffix.lower() == ".png":
                    bad.append(f.name)
                continue
            out.append(_DepthFrame(int(m.group(2)), _stamp_ns(m.group(3), m.group(4)), f))
        if bad:
            raise DatasetError(
                f"{folder}: {len(bad)} PNG name(s) not like "
                f"{prefix}_depth_<frame>_<sec>_<frac>.png (e.g. {sorted(bad)[0]})"
            )
        if not out:
            raise DatasetError(
                f"{folder} holds no depth PNGs named {prefix}_depth_<frame>_<sec>_<frac>.png"
            )
        out.sort(key=lambda d: d.frame)
        frames = [d.frame for d in out]
        if len(set(frames)) != len(frames):
            raise DatasetError(f"{folder}: frame numbers repeat")
        return out

    def _calibration(self, calibration: Path | str | Sequence[Path | str] | None) -> Rig:
        if calibration is not None:
            return load_calibration(calibration)
        participant_dirs = [self.path.parent.parent, self.path.parent]
        if self.processed is not None:
            participant_dirs += [self.processed.parent.parent, self.processed.parent]
        for d in participant_dirs:
            if (
                self.participant
                and (d / f"{self.participant}_intrinsic_calibration.json").is_file()
            ):
                return load_calibration(swdb_calibration_paths(d))
        raise CalibrationError(
            f"no calibration for {self.name}: expected {self.participant or 'participantNN'}"
            f"_intrinsic_calibration.json and _extrinsic_calibration.json in "
            f"{self.path.parent.parent}, or a calibration file"
        )

    def _read_sync(self) -> pd.DataFrame:
        sync_path = None if self.processed is None else self.processed / SYNC_FILE
        if sync_path is None or not sync_path.is_file():
            log.warning(
                "%s: no %s; pairing the depth streams by their stamps", self.name, SYNC_FILE
            )
            return self._sync_by_stamps()
        table = _read_csv(sync_path, "synchronisation table")
        missing = [c for c in SYNC_COLUMNS[:2] if c not in table.columns]
        if missing:
            raise DatasetError(
                f"{sync_path} lacks column(s) {', '.join(missing)} (expected "
                f"{', '.join(SYNC_COLUMNS)}; found {', '.join(table.columns)})"
            )
        for col, cam in (("depth_posture_idx", POSTURE_CAMERA), ("depth_gait_idx", GAIT_CAMERA)):
            values = pd.to_numeric(table[col], errors="coerce")
            if values.isna().any() or (values % 1 != 0).any():
                raise DatasetError(f"{sync_path}: column {col} must hold integer frame numbers")
            table[col] = values.astype(np.int64)
            unknown = sorted(set(table[col]) - set(self._by_frame[cam]))
            if unknown:
                raise DatasetError(
                    f"{sync_path}: {col} names frame(s) {', '.join(map(str, unknown[:5]))} that "
                    f"have no PNG in {DEPTH_FOLDERS[cam]} (frames there: "
                    f"{self.frames[cam][0].frame}…{self.frames[cam][-1].frame})"
                )
        return table.reset_index(drop=True)

    def _sync_by_stamps(self) -> pd.DataFrame:
        p = self.frames[POSTURE_CAMERA]
        period = int(np.median(np.diff([f.stamp_ns for f in p]))) if len(p) > 1 else 33_333_333
        sync = Synchronizer(
            ["posture", "gait"], reference="posture", tolerance_ns=max(period // 2, 1)
        )
        events = [(f.stamp_ns, "posture", f.frame) for f in p]
        events += [(f.stamp_ns, "gait", f.frame) for f in self.frames[GAIT_CAMERA]]
        rows = []
        for stamp, stream, frame in sorted(events):
            rows += sync.push(stream, stamp, frame)
        rows += sync.finish()
        return pd.DataFrame(
            {
                "depth_posture_idx": [m[1]["posture"][1] for m in rows],
                "depth_gait_idx": [m[1]["gait"][1] for m in rows],
            },
            dtype=np.int64,
        )

    def __len__(self) -> int:
        return len(self.sync)

    # --- frame sets ----------------------------------------------------------------------------

    def _read_png(self, f: _DepthFrame) -> np.ndarray:
        img = cv2.imread(str(f.path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise DatasetError(f"depth image {f.path} cannot be read as a PNG")
        if img.dtype != np.uint16 or img.ndim != 2:
            raise DatasetError(
                f"depth image {f.path} is {img.dtype} with shape {img.shape}, expected a "
                "16-bit single-channel PNG in mm"
            )
        return img

    def _frame_set(self, row: int) -> FrameSet:
        fp = self._by_frame[POSTURE_CAMERA][int(self.sync["depth_posture_idx"].iat[row])]
        fg = self._by_frame[GAIT_CAMERA][int(self.sync["depth_gait_idx"].iat[row])]
        return FrameSet(
            index=row,
            time_ns=fp.stamp_ns,
            posture_color=None,
            posture_depth=self._read_png(fp),
            gait_color=None,
            gait_depth=self._read_png(fg),
            stamps={"posture_depth": fp.stamp_ns, "gait_depth": fg.stamp_ns},
        )

    def frame_sets(
        self, *, start: int = 0, stop: int | None = None, threads: int = 1
    ) -> Iterator[FrameSet]:
        """Depth-only frame sets (colours are ``None``), one per synchronisation row.

        Parameters
        ----------
        start, stop : int
            Row range (Python slice semantics).
        threads : int
            PNG decoding threads (OpenCV releases the GIL).

        Yields
        ------
        FrameSet
            ``time_ns`` is the posture depth stamp from the file name.
        """
        if threads < 1:
            raise InputError(f"threads must be ≥ 1, got {threads}")
        rows = range(len(self))[start:stop]
        if threads == 1:
            for r in rows:
                yield self._frame_set(r)
            return
        pending: deque[Future[FrameSet]] = deque()
        with ThreadPoolExecutor(threads, thread_name_prefix="gaitlab-swdb") as pool:
            try:
                for r in rows:
                    pending.append(pool.submit(self._frame_set, r))
                    if len(pending) >= 2 * threads:
                        yield pending.popleft().result()
                while pending:
                    yield pending.popleft().result()
            finally:
                for fut in pending:
                    fut.cancel()

    # --- skeleton ------------------------------------------------------------------------------

    def _skeleton_file(self, name: str) -> Path | None:
        if self.processed is None:
            return None
        path = self.processed / name
        return path if path.is_file() else None

    def _segments(self, table: pd.DataFrame, path: Path, axes: Sequence[str]) -> np.ndarray:
        needed = [f"{seg}_{a}" for seg in XSENS_TO_GAITLAB.values() for a in axes]
        missing = [c for c in needed if c not in table.columns]
        if missing:
            shown = ", ".join(missing[:6]) + (" …" if len(missing) > 6 else "")
            raise DatasetError(
                f"{path} lacks column(s) {shown} (expected <segment>_{'/_'.join(axes)} for the "
                f"Xsens segments {', '.join(sorted(set(XSENS_TO_GAITLAB.values())))})"
            )
        if len(table) != len(self):
            raise DatasetError(
                f"{path} has {len(table)} rows, expected one per row of {SYNC_FILE} ({len(self)})"
            )
        cols = [f"{XSENS_TO_GAITLAB[k]}_{a}" for k in POSE_KEYPOINTS for a in axes]
        values = table[cols].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=np.float64)
        return values.reshape(len(table), len(POSE_KEYPOINTS), len(axes))

    def skeleton_3d(self) -> np.ndarray | None:
        """The Xsens skeleton mapped to the 17 keypoints, posture optical frame, m.

        Returns
        -------
        ndarray, shape (n_frame_sets, 17, 3), or None
            None when the trial has no ``aligned_skeleton_3d.csv``.
        """
        path = self._skeleton_file(SKELETON_3D_FILE)
        if path is None:
            return None
        return self._segments(_read_csv(path, "skeleton table"), path, ("x", "y", "z"))

    def skeleton_2d(self, camera: str, /) -> np.ndarray | None:
        """The skeleton projected into a camera, px: shape (n_frame_sets, 17, 2), or None."""
        if camera not in CAMERAS:
            raise InputError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
        path = self._skeleton_file(SKELETON_2D_FILES[camera])
        if path is None:
            return None
        return self._segments(_read_csv(path, "2D skeleton table"), path, ("x", "y"))

    def skeleton_table(self, *, frame: str = "walker") -> pd.DataFrame | None:
        """The 3D skeleton as a trajectory table (gaitlab.skeleton layout).

        Parameters
        ----------
        frame : {"walker", "posture_camera"}
            The walker frame uses the rig's posture mounting (a documented default for this
            database, see :mod:`gaitlab.bags.calibration_files`).

        Returns
        -------
        DataFrame or None
            ``time_s`` from the first frame set; None without a skeleton file.
        """
        kp = self.skeleton_3d()
        if kp is None:
            return None
        if frame == "walker":
            kp = self.rig.posture.to_walker(kp)
        elif frame != POSTURE_CAMERA:
            raise InputError(f"frame must be 'walker' or 'posture_camera', got {frame!r}")
        t = (self.time_ns - self.time_ns[0]) / 1e9
        return keypoints_to_table(t, pad_pose_keypoints(kp))

    def projection_error_px(self) -> float | None:
        """Median distance between the projected 3D skeleton and the 2D posture file, px.

        A check of the frame assumption (module notes): near 0 when the 3D file is in the posture
        optical frame. None when either file is absent.
        """
        kp, uv = self.skeleton_3d(), self.skeleton_2d(POSTURE_CAMERA)
        if kp is None or uv is None:
            return None
        proj = self.rig.posture.intrinsics.project(kp)
        d = np.linalg.norm(proj - uv, axis=-1)
        return float(np.nanmedian(d)) if np.isfinite(d).any() else None

    def describe(self) -> dict[str, Any]:
        """A JSON-ready summary: folders, counts, span, calibration."""
        span = (self.time_ns[-1] - self.time_ns[0]) / 1e9 if len(self) > 1 else 0.0
        return {
            "kind": "smart_walker_database_trial",
            "path": str(self.path),
            "processed": None if self.processed is None else str(self.processed),
            "participant": self.participant,
            "frame_sets": len(self),
            "depth_frames": {cam: len(f) for cam, f in self.frames.items()},
            "duration_s": round(float(span), 6),
            "skeleton": self._skeleton_file(SKELETON_3D_FILE) is not None,
            "rig": self.rig.to_dict(),
        }


def open_swdb_trial(path: Path | str, /, **options: Any) -> SwdbTrial:
    """Open a Smart Walker Database trial (see :class:`SwdbTrial` for the options)."""
    return SwdbTrial(path, **options)


def write_swdb_trial(
    root: Path | str,
    /,
    *,
    participant: str = "participant00",
    sequence: str = "straight_0.5",
    repetition: str = "corner1",
    rig: Rig,
    time_ns: np.ndarray,
    posture_depth_mm: Sequence[np.ndarray],
    gait_depth_mm: Sequence[np.ndarray],
    skeleton_posture_m: np.ndarray | None = None,
    gait_offset_ns: int = 0,
) -> Path:
    """Write a trial in the database's layout (for tests and demos); return its raw folder.

    Parameters
    ----------
    root : Path
        Database root (``raw_data`` and ``processed_data`` are created in it).
    participant, sequence, repetition : str
        Names as in the database (``participant03``, ``straight_0.5``, ``corner1``).
    rig : Rig
        Written as the participant's intrinsic and extrinsic JSON (``CamGaitToPostureTransform``).
    time_ns : ndarray of int, shape (n,)
        Posture depth stamps; the gait stamps are ``time_ns + gait_offset_ns``.
    posture_depth_mm, gait_depth_mm : sequence of ndarray of uint16, shape (H, W)
        Depth images.
    skeleton_posture_m : ndarray, shape (n, 17, 3), optional
        Keypoints in the posture optical frame; written as the 23-segment aligned skeleton
        (3D and both 2D projections), unmapped segments from their nearest mapped neighbour.

    Returns
    -------
    Path
        ``root/raw_data/<participant>/<participant>_<sequence>/<participant>_<sequence>_<rep>``.
    """
    import json

    root = Path(root)
    n = len(time_ns)
    if len(posture_depth_mm) != n or len(gait_depth_mm) != n:
        raise InputError("time_ns and both depth sequences must have the same length")
    trial = f"{participant}_{sequence}_{repetition}"
    rel = Path(participant) / f"{participant}_{sequence}" / trial
    raw = root / "raw_data" / rel
    processed = root / "processed_data" / rel
    for cam, images in ((POSTURE_CAMERA, posture_depth_mm), (GAIT_CAMERA, gait_depth_mm)):
        folder = raw / DEPTH_FOLDERS[cam]
        folder.mkdir(parents=True, exist_ok=True)
        prefix = cam.removesuffix("_camera")
        offset = gait_offset_ns if cam == GAIT_CAMERA else 0
        for i, img in enumerate(images):
            sec, nsec = divmod(int(time_ns[i]) + offset, 1_000_000_000)
            name = f"{prefix}_depth_{i}_{sec}_{nsec:09d}.png"
            with atomic_path(folder / name) as tmp:  # the temporary name keeps ".png"
                if not cv2.imwrite(str(tmp), np.asarray(img, np.uint16)):
                    raise DatasetError(f"cannot write {folder / name}")
    part = root / "raw_data" / participant
    intr = {
        cam: np.array(
            [
                [rig.camera(cam).intrinsics.fx, 0, rig.camera(cam).intrinsics.cx, 0],
                [0, rig.camera(cam).intrinsics.fy, rig.camera(cam).intrinsics.cy, 0],
                [0, 0, 1, 0],
                [0, 0, 0, 1],
            ]
        ).tolist()
        for cam in CAMERAS
    }
    extr = {
        "CamGaitToPostureTransform": rig.posture_from_gait.tolist(),
        "CamPostureToLeftHandleTranslation": [0.2, -0.25, 0.3],
        "CamPostureToRightHandleTranslation": [-0.2, -0.25, 0.3],
        "PropOrientation": [0.0, 0.0, 0.0],
    }
    (part / f"{participant}_intrinsic_calibration.json").write_text(json.dumps(intr, indent=1))
    (part / f"{participant}_extrinsic_calibration.json").write_text(json.dumps(extr, indent=1))
    processed.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(
        {
            "depth_posture_idx": np.arange(n),
            "depth_gait_idx": np.arange(n),
            "xsense_idx": np.arange(n) * 2,
        }
    ).to_csv(processed / SYNC_FILE, index=False)
    if skeleton_posture_m is not None:
        kp = np.asarray(skeleton_posture_m, dtype=np.float64)
        if kp.shape != (n, len(POSE_KEYPOINTS), 3):
            raise InputError(f"skeleton_posture_m must have shape ({n}, 17, 3), got {kp.shape}")
        seg_of = {v: k for k, v in XSENS_TO_GAITLAB.items()}
        stand_in = {"l5": "pelvis", "l3": "pelvis", "t8": "mid_spine", "head": "neck"}
        stand_in |= {"right_shoulder": "r_shoulder", "left_shoulder": "l_shoulder"}

        def seg_points(points: np.ndarray) -> dict[str, np.ndarray]:
            out = {}
            for seg in XSENS_SEGMENTS:
                kp_name = seg_of.get(seg) or stand_in[seg]
                out[seg] = points[:, POSE_KEYPOINTS.index(kp_name)]
            return out

        cols3 = {
            f"{seg}_{a}": v[:, j] for seg, v in seg_points(kp).items() for j, a in enumerate("xyz")
        }
        pd.DataFrame(cols3).to_csv(processed / SKELETON_3D_FILE, index=False)
        for cam in CAMERAS:
            cam_kp = (
                kp if cam == POSTURE_CAMERA else (rig.gait.from_walker(rig.posture.to_walker(kp)))
            )
            uv = rig.camera(cam).intrinsics.project(cam_kp)
            cols2 = {
                f"{seg}_{a}": v[:, j]
                for seg, v in seg_points(uv).items()
                for j, a in enumerate("xy")
            }
            pd.DataFrame(cols2).to_csv(processed / SKELETON_2D_FILES[cam], index=False)
    return raw
