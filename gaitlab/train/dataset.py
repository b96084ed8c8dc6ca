"""Training and evaluation datasets: cached, prepared tensors per recorded session.

A dataset is a folder of *session caches*, one sub-folder per session, each built once from

- a simulated bag and its ground truth (``<bag>.truth/``, :func:`cache_simulated_session`), or
- a trial folder of the Smart Walker Database, read by :mod:`gaitlab.bags.swdb`
  (:func:`cache_swdb_trial`),

so training never re-renders or re-decodes. Frame sets are sub-sampled to 10 Hz as the paper
does ("Dataset Preparation"). A session cache holds:

============================  =======================  ==========================================
file                          shape, dtype             content
============================  =======================  ==========================================
``inputs.npy``                (N, 2, 224, 128) f16     the model input (``preprocess_frame_set``)
``depth_posture_mm.npy``      (N, 480, 640) u16        full-resolution depth (for the 3D-Stage)
``depth_gait_mm.npy``         (N, 480, 640) u16
``keypoints_2d_px.npy``       (N, 17, 2) f32           true 2D keypoint in its camera, NaN if unseen
``camera_index.npy``          (N, 17) i8               0 posture, 1 gait
``visible.npy``               (N, 17) bool
``keypoints_posture_m.npy``   (N, 17, 3) f32           true 3D keypoints, posture camera frame
``time_s.npy``                (N,) f64                 frame-set time
``session.json``              —                        source, kind, subject, rig, scenario
============================  =======================  ==========================================

The 2D target of a keypoint is its projection in the camera its body part belongs to (torso,
arms and hips: posture; knees and feet: gait), hidden or not, wherever it falls inside that
image (as the paper's ground truth, the Xsens skeleton projected into the images); only a
keypoint outside its camera's image is masked out of the 2D loss. ``visible.npy`` says whether
the camera actually sees it (caches made before 2026-12-18 masked hidden keypoints: their
``keypoints_2d_px.npy`` is NaN where ``visible`` is false).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from gaitlab.calibration import Rig
from gaitlab.errors import DatasetError
from gaitlab.io.atomic import atomic_path, check_output_path
from gaitlab.pose.preprocess import MODEL_SIZE, N_CHANNELS, camera_to_model_px
from gaitlab.skeleton import GAIT_CAMERA_KEYPOINTS, N_POSE_KEYPOINTS, POSE_KEYPOINTS

log = logging.getLogger(__name__)

CACHE_FILES: Final[dict[str, tuple[tuple[int, ...], str]]] = {
    "inputs.npy": ((N_CHANNELS, *MODEL_SIZE), "float16"),
    "depth_posture_mm.npy": ((480, 640), "uint16"),
    "depth_gait_mm.npy": ((480, 640), "uint16"),
    "keypoints_2d_px.npy": ((N_POSE_KEYPOINTS, 2), "float32"),
    "camera_index.npy": ((N_POSE_KEYPOINTS,), "int8"),
    "visible.npy": ((N_POSE_KEYPOINTS,), "bool"),
    "keypoints_posture_m.npy": ((N_POSE_KEYPOINTS, 3), "float32"),
    "time_s.npy": ((), "float64"),
}
"""Files of a session cache: per-frame shape (after the frame axis) and dtype."""
SESSION_FILE: Final[str] = "session.json"
TRAIN_RATE_HZ: Final[float] = 10.0

PREFERRED_CAMERA: Final[np.ndarray] = np.array(
    [1 if name in GAIT_CAMERA_KEYPOINTS else 0 for name in POSE_KEYPOINTS], dtype=np.int8
)
"""Camera each keypoint's 2D target comes from: 0 posture, 1 gait (the camera meant to see it,
:data:`gaitlab.skeleton.CAMERA_KEYPOINTS`)."""


def choose_target_camera(
    uv_posture_px: np.ndarray,
    visible_posture: np.ndarray,
    uv_gait_px: np.ndarray,
    visible_gait: np.ndarray,
    /,
    *,
    image_size: tuple[int, int] = (640, 480),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pick each keypoint's 2D target: its projection in the camera its body part belongs to.

    Parameters
    ----------
    uv_posture_px, uv_gait_px : ndarray, shape (N, 17, 2)
        Projections in each camera (640×480 px), hidden or not.
    visible_posture, visible_gait : ndarray of bool, shape (N, 17)
        Whether the camera actually sees the keypoint (not hidden behind a body part).
    image_size : (int, int)
        (width, height) of both cameras' images.

    Returns
    -------
    uv_px : ndarray, shape (N, 17, 2)
        The projection in the keypoint's camera (:data:`PREFERRED_CAMERA`: torso, arms and hips
        the posture camera, knees and feet the gait camera) wherever it falls inside that
        image, hidden or not — as the paper's ground truth, the Xsens skeleton projected into
        the image, is; NaN outside the image.
    camera_index : ndarray of int8, shape (N, 17)
    visible : ndarray of bool, shape (N, 17)
        Whether that camera sees it (a flag for evaluation; training supervises every finite
        target).
    """
    vp = np.asarray(visible_posture, dtype=bool)
    vg = np.asarray(visible_gait, dtype=bool)
    cam = np.broadcast_to(PREFERRED_CAMERA, vp.shape).astype(np.int8)
    on_gait = (cam == 1)[..., None]
    uv = np.where(on_gait, uv_gait_px, uv_posture_px).astype(np.float64)
    w, h = image_size
    # Pixel centres at integers: the image spans [-0.5, w - 0.5) (as the renderer's visibility).
    inside = (
        np.isfinite(uv).all(axis=-1)
        & (uv[..., 0] >= -0.5) & (uv[..., 0] < w - 0.5)
        & (uv[..., 1] >= -0.5) & (uv[..., 1] < h - 0.5)
    )
    uv[~inside] = np.nan
    visible = np.where(cam == 1, vg, vp) & inside
    return uv, cam, visible


def subsample_indices(time_s: np.ndarray, /, *, rate_hz: float = TRAIN_RATE_HZ) -> np.ndarray:
    """Indices of the frames kept when sub-sampling to ``rate_hz`` (first of each slot)."""
    t = np.asarray(time_s, dtype=np.float64)
    if t.size == 0:
        return np.zeros(0, dtype=np.intp)
    slot = np.floor((t - t[0]) * rate_hz + 1e-6).astype(np.int64)
    _, first = np.unique(slot, return_index=True)
    return np.sort(first)


def write_session_cache(
    folder: Path | str,
    /,
    *,
    arrays: dict[str, np.ndarray],
    info: dict[str, Any],
    overwrite: bool = False,
) -> Path:
    """Write one session cache atomically (see the module docstring for the files)."""
    folder = Path(folder)
    check_output_path(folder, overwrite=overwrite, what="session cache", folder=True)
    n = len(arrays["time_s.npy"])
    for name, (shape, _dtype) in CACHE_FILES.items():
        if name not in arrays:
            raise DatasetError(f"session cache {folder}: no array for {name}")
        a = arrays[name]
        if a.shape != (n, *shape):
            raise DatasetError(
                f"session cache {folder}: {name} has shape {a.shape}, expected {(n, *shape)}"
            )
    with atomic_path(folder, directory=True) as tmp:
        for name, (_, dtype) in CACHE_FILES.items():
            np.save(tmp / name, np.ascontiguousarray(arrays[name], dtype=dtype))
        (tmp / SESSION_FILE).write_text(
            json.dumps({**info, "n_frames": n}, indent=2), encoding="utf-8"
        )
    return folder


@dataclass
class SessionCache:
    """One cached session, arrays memory-mapped (see the module docstring)."""

    folder: Path
    info: dict[str, Any]
    arrays: dict[str, np.ndarray]

    @property
    def n_frames(self) -> int:
        """Number of frame sets."""
        return int(self.arrays["time_s.npy"].shape[0])

    @property
    def rig(self) -> Rig:
        """The session's calibration."""
        return Rig.from_dict(self.info["rig"], source=str(self.folder / SESSION_FILE))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]


def load_session_cache(folder: Path | str, /) -> SessionCache:
    """Open a session cache, checking every file and that all hold the same number of frames.

    Raises
    ------
    DatasetError
        A file is missing or unreadable, has the wrong shape or dtype, or the frame counts
        differ between files.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"dataset folder {folder} does not exist")
    expected = ", ".join([*CACHE_FILES, SESSION_FILE])
    missing = [n for n in [*CACHE_FILES, SESSION_FILE] if not (folder / n).is_file()]
    if missing:
        raise DatasetError(
            f"session cache {folder} lacks {', '.join(missing)} (expected {expected}; "
            "build it with `gaitlab dataset build`)"
        )
    try:
        info = json.loads((folder / SESSION_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise DatasetError(f"cannot read {folder / SESSION_FILE}: {err}") from err
    if not isinstance(info, dict) or "rig" not in info:
        raise DatasetError(f"{folder / SESSION_FILE} lacks the 'rig' entry (the calibration)")
    arrays: dict[str, np.ndarray] = {}
    for name, (shape, dtype) in CACHE_FILES.items():
        try:
            a = np.load(folder / name, mmap_mode="r")
        except (OSError, ValueError) as err:
            raise DatasetError(f"cannot read {folder / name}: {err}") from err
        if a.shape[1:] != shape or a.dtype != np.dtype(dtype):
            raise DatasetError(
                f"{folder / name} has shape {a.shape} and dtype {a.dtype}, "
                f"expected (N, {', '.join(map(str, shape))}) {dtype}".replace(", )", ")")
            )
        arrays[name] = a
    counts = {name: a.shape[0] for name, a in arrays.items()}
    if len(set(counts.values())) != 1:
        n_ref = counts["time_s.npy"]
        bad = next(name for name, c in counts.items() if c != n_ref)
        raise DatasetError(
            f"session cache {folder}: mismatched frame counts, {bad} has {counts[bad]} frames "
            f"but time_s.npy has {n_ref}"
        )
    declared = info.get("n_frames")
    if declared is not None and declared != counts["time_s.npy"]:
        raise DatasetError(
            f"session cache {folder}: {SESSION_FILE} says {declared} frames, "
            f"the arrays hold {counts['time_s.npy']}"
        )
    return SessionCache(folder=folder, info=info, arrays=arrays)


def find_session_caches(roots: Iterable[Path | str], /) -> list[Path]:
    """Session-cache folders among ``roots``: each root is a cache or a folder of caches."""
    out: list[Path] = []
    for root in map(Path, roots):
        if (root / SESSION_FILE).is_file():
            out.append(root)
            continue
        if not root.is_dir():
            raise DatasetError(f"dataset folder {root} does not exist")
        found = sorted(
            p.parent for p in root.glob(f"*/{SESSION_FILE}") if not p.parent.name.startswith(".")
        )
        partial = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
        if not found:
            raise DatasetError(
                f"dataset folder {root} holds no session caches (expected sub-folders with "
                f"{SESSION_FILE} and the arrays of `gaitlab dataset build`"
                + (f"; found {', '.join(p.name for p in partial[:3])}" if partial else "")
                + ")"
            )
        out.extend(found)
    return out


class PoseDataset:
    """Several session caches concatenated; the model inputs are held in memory.

    Parameters
    ----------
    roots : sequence of Path
        Session caches or folders of them.
    """

    def __init__(self, roots: Sequence[Path | str], /) -> None:
        self.sessions = [load_session_cache(p) for p in find_session_caches(roots)]
        if not self.sessions:
            raise DatasetError("no session caches given")
        self.inputs = np.concatenate([np.asarray(s["inputs.npy"]) for s in self.sessions])
        self.uv_camera_px = np.concatenate([s["keypoints_2d_px.npy"] for s in self.sessions])
        self.camera_index = np.concatenate([s["camera_index.npy"] for s in self.sessions])
        self.visible = np.concatenate([s["visible.npy"] for s in self.sessions])
        self.keypoints_posture_m = np.concatenate(
            [s["keypoints_posture_m.npy"] for s in self.sessions]
        ).astype(np.float64)
        self.session_of = np.concatenate(
            [np.full(s.n_frames, i, dtype=np.intp) for i, s in enumerate(self.sessions)]
        )
        self.index_in_session = np.concatenate([np.arange(s.n_frames) for s in self.sessions])
        self.time_s = np.concatenate(
            [np.asarray(s["time_s.npy"], dtype=np.float64) for s in self.sessions]
        )
        # Every keypoint with a target is supervised, hidden or not; ``visible`` (what the
        # camera sees) is kept for evaluation.
        supervised = np.isfinite(self.uv_camera_px).all(axis=-1)
        uv = camera_to_model_px(np.nan_to_num(self.uv_camera_px), self.camera_index)
        uv[~supervised] = np.nan
        self.uv_model_px = uv
        self.supervised = supervised

    def __len__(self) -> int:
        return int(self.inputs.shape[0])

    def depth_frames(self, indices: np.ndarray, /) -> tuple[np.ndarray, np.ndarray]:
        """Full-resolution depth (posture, gait), each (len(indices), 480, 640) uint16."""
        idx = np.asarray(indices)
        posture = np.empty((len(idx), 480, 640), dtype=np.uint16)
        gait = np.empty_like(posture)
        for j, i in enumerate(idx):
            s = self.sessions[self.session_of[i]]
            k = self.index_in_session[i]
            posture[j] = s["depth_posture_mm.npy"][k]
            gait[j] = s["depth_gait_mm.npy"][k]
        return posture, gait

    def rigs(self, indices: np.ndarray, /) -> list[Rig]:
        """Calibration of each sample's session."""
        cache: dict[int, Rig] = {}
        out = []
        for i in np.asarray(indices):
            si = int(self.session_of[i])
            if si not in cache:
                cache[si] = self.sessions[si].rig
            out.append(cache[si])
        return out

    def describe(self) -> str:
        """One line: sessions, frames and sources (for the model's ``training_data``)."""
        kinds = sorted({str(s.info.get("kind", "unknown")) for s in self.sessions})
        subjects = sorted({str(s.info.get("subject", s.folder.name)) for s in self.sessions})
        return (
            f"{len(self.sessions)} sessions ({', '.join(kinds)}), {len(self)} frame sets at "
            f"{TRAIN_RATE_HZ:g} Hz, {len(subjects)} subjects"
        )


def _subsampler(rate_hz: float) -> Any:
    last: list[int | None] = [None]

    def keep(t_s: float) -> bool:
        slot = int(np.floor(t_s * rate_hz + 1e-6))
        if last[0] is not None and slot == last[0]:
            return False
        last[0] = slot
        return True

    return keep


def cache_simulated_session(
    bag: Path | str,
    out: Path | str,
    /,
    *,
    rate_hz: float = TRAIN_RATE_HZ,
    overwrite: bool = False,
) -> Path:
    """Build the session cache of a simulated bag and its ground truth ``<bag>.truth/``.

    Parameters
    ----------
    bag : Path
        ROS1 ``.bag`` or ROS2 folder written by ``gaitlab simulate``.
    out : Path
        The session-cache folder to write.
    rate_hz : float
        Frame sets kept per second (the paper trains at 10 Hz).
    overwrite : bool

    Raises
    ------
    DatasetError
        No truth beside the bag, images not 640×480, or no frame set matched to the truth.
    """
    from gaitlab.bags.read import open_session
    from gaitlab.bags.sync import iter_frame_sets
    from gaitlab.errors import GaitlabError
    from gaitlab.pose.preprocess import preprocess_frame_set
    from gaitlab.simulate.session import load_truth
    from gaitlab.skeleton import pixel_columns, table_to_keypoints, upgrade_legacy_columns

    bag = Path(bag)
    out = Path(out)
    check_output_path(out, overwrite=overwrite, what="session cache", folder=True)
    try:
        truth = load_truth(bag)
    except GaitlabError as err:
        raise DatasetError(f"cannot build a training session from {bag}: {err}") from err
    t_truth, kp_post, _ = table_to_keypoints(
        truth.trajectories_posture_camera, source=str(truth.truth_dir)
    )
    kp_post = kp_post[:, :N_POSE_KEYPOINTS]  # the models' targets: no calcaneus
    table2d = upgrade_legacy_columns(truth.keypoints_2d)
    uv_vis = {}
    for cam_name in ("posture_camera", "gait_camera"):
        cols = pixel_columns(cam_name, POSE_KEYPOINTS)
        missing = [c for c in cols if c not in table2d]
        if missing:
            raise DatasetError(
                f"{truth.truth_dir / 'keypoints_2d.csv'} lacks {missing[0]} "
                "(expected time_s and {camera}_{keypoint}_u/_v/_visible for both cameras)"
            )
        a = table2d[cols].to_numpy(dtype=np.float64).reshape(len(table2d), N_POSE_KEYPOINTS, 3)
        uv_vis[cam_name] = (a[..., :2], a[..., 2] > 0.5)
    t2d = table2d["time_s"].to_numpy(dtype=np.float64)
    if len(t2d) != len(t_truth) or not np.allclose(t2d, t_truth, atol=1e-6):
        raise DatasetError(
            f"{truth.truth_dir}: keypoints_2d.csv and trajectories_posture_camera.csv have "
            f"different frame times ({len(t2d)} and {len(t_truth)} rows)"
        )
    tol_s = 0.5 / float(truth.scenario.fps)
    keep = _subsampler(rate_hz)
    rows: list[int] = []
    xs, dps, dgs, times = [], [], [], []
    with open_session(bag) as reader:
        rig = reader.rig
        for fs in iter_frame_sets(reader):
            if fs.posture_depth is None or fs.gait_depth is None:
                continue
            t = (fs.time_ns - truth.start_stamp_ns) / 1e9
            j = int(np.argmin(np.abs(t_truth - t)))
            if abs(t_truth[j] - t) > tol_s or not keep(t):
                continue
            if fs.posture_depth.shape != (480, 640) or fs.gait_depth.shape != (480, 640):
                raise DatasetError(
                    f"{bag}: images are {fs.posture_depth.shape[1]}×{fs.posture_depth.shape[0]}"
                    ", the pose models need 640×480 (simulate without a reduced render size)"
                )
            xs.append(
                preprocess_frame_set(
                    fs.posture_color, fs.posture_depth, fs.gait_color, fs.gait_depth
                ).astype(np.float16)
            )
            dps.append(np.array(fs.posture_depth, dtype=np.uint16))
            dgs.append(np.array(fs.gait_depth, dtype=np.uint16))
            times.append(t)
            rows.append(j)
    if not rows:
        raise DatasetError(
            f"no frame set of {bag} matches a ground-truth frame of "
            f"{truth.truth_dir} (within {tol_s * 1000:.0f} ms)"
        )
    idx = np.asarray(rows)
    uv, cam, visible = choose_target_camera(
        uv_vis["posture_camera"][0][idx],
        uv_vis["posture_camera"][1][idx],
        uv_vis["gait_camera"][0][idx],
        uv_vis["gait_camera"][1][idx],
    )
    scen = truth.scenario
    info = {
        "kind": "simulated",
        "source": str(bag),
        "subject": f"sim-seed{scen.seed}",
        "scenario": scen.to_dict(),
        "rig": rig.to_dict(),
        "rate_hz": rate_hz,
    }
    arrays = {
        "inputs.npy": np.stack(xs),
        "depth_posture_mm.npy": np.stack(dps),
        "depth_gait_mm.npy": np.stack(dgs),
        "keypoints_2d_px.npy": uv.astype(np.float32),
        "camera_index.npy": cam,
        "visible.npy": visible,
        "keypoints_posture_m.npy": kp_post[idx].astype(np.float32),
        "time_s.npy": np.asarray(times, dtype=np.float64),
    }
    log.info("cached %d frame sets of %s into %s", len(rows), bag, out)
    return write_session_cache(out, arrays=arrays, info=info, overwrite=overwrite)


def build_session_cache(
    source: Path | str,
    out: Path | str,
    /,
    *,
    rate_hz: float = TRAIN_RATE_HZ,
    overwrite: bool = False,
) -> Path:
    """Cache one source: a simulated bag (with its truth) or a Smart Walker Database trial.

    A Smart Walker Database trial folder (:func:`gaitlab.bags.swdb.is_swdb_trial`) is read as such
    (:func:`cache_swdb_trial`); anything else as a simulated bag
    (:func:`cache_simulated_session`).
    """
    src = Path(source)
    if not src.exists():
        raise DatasetError(f"dataset source {src} does not exist")
    from gaitlab.bags.swdb import is_swdb_trial

    if is_swdb_trial(src):
        return cache_swdb_trial(src, out, rate_hz=rate_hz, overwrite=overwrite)
    return cache_simulated_session(src, out, rate_hz=rate_hz, overwrite=overwrite)


def cache_swdb_trial(
    trial: Path | str,
    out: Path | str,
    /,
    *,
    rate_hz: float = TRAIN_RATE_HZ,
    overwrite: bool = False,
) -> Path:
    """Build the session cache of a Smart Walker Database trial (depth only, Xsens skeleton).

    The trial is read by :class:`gaitlab.bags.swdb.SwdbTrial` (strict about the layout). The
    image channel is zero (the database publishes depth only). A keypoint's 2D target is its
    projection in the camera whose image it falls in (both: the camera of its body part, as
    :func:`choose_target_camera`); the 3D target is the aligned skeleton in the posture frame.

    Raises
    ------
    DatasetError
        The folder is not a trial, lacks the aligned skeleton, or its files disagree.
    """
    from gaitlab.bags.swdb import open_swdb_trial
    from gaitlab.pose.preprocess import preprocess_frame_set
    from gaitlab.skeleton import GAIT_CAMERA, POSTURE_CAMERA

    trial_path, out = Path(trial), Path(out)
    check_output_path(out, overwrite=overwrite, what="session cache", folder=True)
    t = open_swdb_trial(trial_path)
    kp3d = t.skeleton_3d()
    uv_p, uv_g = t.skeleton_2d(POSTURE_CAMERA), t.skeleton_2d(GAIT_CAMERA)
    if kp3d is None or uv_p is None or uv_g is None:
        raise DatasetError(
            f"Smart Walker Database trial {trial_path} has no aligned skeleton (expected "
            "aligned_skeleton_3d.csv, aligned_skeleton_2d_posture.csv and "
            "aligned_skeleton_2d_gait.csv in its processed_data folder)"
        )
    time_s = (t.time_ns - t.time_ns[0]) / 1e9
    keep = subsample_indices(time_s, rate_hz=rate_hz)
    xs, dps, dgs = [], [], []
    wanted = set(keep.tolist())
    for fs in t.frame_sets():
        if fs.index not in wanted:
            continue
        assert fs.posture_depth is not None and fs.gait_depth is not None
        if fs.posture_depth.shape != (480, 640) or fs.gait_depth.shape != (480, 640):
            raise DatasetError(
                f"{trial_path}: depth images are {fs.posture_depth.shape}, expected (480, 640)"
            )
        xs.append(
            preprocess_frame_set(None, fs.posture_depth, None, fs.gait_depth).astype(np.float16)
        )
        dps.append(np.array(fs.posture_depth, dtype=np.uint16))
        dgs.append(np.array(fs.gait_depth, dtype=np.uint16))

    def inside(uv: np.ndarray, cam: str) -> np.ndarray:
        k = t.rig.camera(cam).intrinsics
        p = t.rig.camera(cam).from_walker(t.rig.posture.to_walker(kp3d[keep]))
        return (
            np.isfinite(uv).all(-1)
            & (uv[..., 0] >= 0)
            & (uv[..., 0] <= k.width - 1)
            & (uv[..., 1] >= 0)
            & (uv[..., 1] <= k.height - 1)
            & (p[..., 2] > 0)
        )

    up, ug = uv_p[keep], uv_g[keep]
    uv, cam, visible = choose_target_camera(
        up, inside(up, POSTURE_CAMERA), ug, inside(ug, GAIT_CAMERA)
    )
    info = {
        "kind": "smart_walker_database",
        "source": str(trial_path),
        "subject": t.participant or trial_path.name,
        "trial": t.name,
        "rig": t.rig.to_dict(),
        "rate_hz": rate_hz,
    }
    arrays = {
        "inputs.npy": np.stack(xs),
        "depth_posture_mm.npy": np.stack(dps),
        "depth_gait_mm.npy": np.stack(dgs),
        "keypoints_2d_px.npy": uv.astype(np.float32),
        "camera_index.npy": cam,
        "visible.npy": visible,
        "keypoints_posture_m.npy": kp3d[keep].astype(np.float32),
        "time_s.npy": time_s[keep],
    }
    log.info("cached %d frame sets of %s into %s", len(keep), trial_path, out)
    return write_session_cache(out, arrays=arrays, info=info, overwrite=overwrite)
