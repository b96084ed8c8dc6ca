"""Options of ``gaitlab analyze``, validated in one place and fingerprinted for batch resume.

:class:`AnalyzeConfig` holds every option; :func:`config_from_options` builds it from the
options as ``gaitlab analyze`` and ``gaitlab batch`` take them (one function for both commands
and for Python callers that start from the same words: ``STREAM=TOPIC`` overrides, report on or
off, PDF or not).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from gaitlab.errors import InputError

# This module imports no part of the engine at its top: the command line reads its options'
# defaults from here at start-up (``gaitlab.cli._analysis``), before anything heavy loads. The
# method names are checked against their owners (the gait engine, the pose stream) when a
# configuration is made.

FILTERS: tuple[str, ...] = ("lowpass", "one_euro", "none")
"""Temporal filters: zero-phase Butterworth (offline default), the paper's One-Euro, none."""

REPORT_FORMATS: tuple[str, ...] = ("html", "pdf")

DEFAULT_MIN_CYCLE_CONF = 0.1
"""Mean core-keypoint confidence below which a cycle is invalid, when the model recommends none.

The confidence is a heatmap peak, not a calibrated probability: on frames where the shipped
models are right the core keypoints' mean peak stays well below 0.5 (measured:
docs/measurements.md), so the metrics engine's default (0.5, meant for calibrated confidences)
would reject every cycle."""

ANALYSIS_REVISION: Final[str] = "2026-12-24b"
"""The analysis's own revision, part of :meth:`AnalyzeConfig.fingerprint`: changed whenever a
change of gaitlab changes the numbers of a session analysed with the same options and models
(2026-12-24: the shank's width measured across dark fabric's depth holes; the toes' despike;
2026-12-24b: ankles at the gait image's top edge unseen for the angles, the shank length bounded
by half the leg),
so that ``gaitlab batch`` analyses such a session again instead of keeping its older result."""

# Options that change how fast a result comes, never what it is: left out of the fingerprint.
_SPEED_ONLY = frozenset(
    {"threads", "decode_threads", "batch_size", "pose_workers", "overlay_frames",
     "video", "language", "export_trc"}  # the overlay video, the report's language and the
    # TRC export change no number
)
# Options that only decide which warnings are given (the rig self-check's tolerances).
_WARNINGS_ONLY = frozenset({"rig_check", "rig_check_height_m", "rig_check_angle_deg"})


@dataclass(frozen=True)
class AnalyzeConfig:
    """Everything that decides how a session is analysed.

    Attributes
    ----------
    model_dir : str or None
        Folder with ``pose2d.onnx`` and ``lift3d.onnx``; ``None`` uses the shipped models.
    calibration : tuple of str
        Calibration file(s) overriding the bag's camera_info and ``/tf_static`` (gaitlab JSON or
        the Smart Walker Database's intrinsic + extrinsic JSON files).
    posture_from_gait : str or None
        A file with the measured transform from the gait camera to the posture camera
        (:func:`gaitlab.bags.calibration_files.load_posture_from_gait`), used when the bag has no
        ``/tf_static`` and no calibration file is given: the gait camera's pose then comes from
        its floor and the posture camera's through this transform (without it, from the
        walker's documented mounting).
    profile : str or None
        A topic profile file (see :func:`gaitlab.bags.read.read_profile`).
    topics : dict of str to str
        Topic overrides by stream key (``posture_color``, ``posture_depth``, ``gait_color``,
        ``gait_depth``, ``odom``).
    single_camera : bool
        Analyse a bag that has one camera only (the keypoints of the other half are missing).
    depth_only : bool
        Ignore the colour streams (the model then sees depth only, as on the Smart Walker
        Database).
    sync_tolerance_s : float or None
        Largest stamp difference inside a frame set; half a frame period when ``None``.
    conf_threshold : float or None
        Keypoints whose 2D confidence is below this become NaN. ``None``: the model contract's
        thresholds, per keypoint where it has them
        (:class:`gaitlab.pose.thresholds.ConfidenceThresholds`, the policy's owner).
    min_cycle_conf : float or None
        Lowest mean confidence of the core keypoints over a gait cycle for it to be valid;
        ``None`` takes the model's recommendation (metadata ``min_cycle_conf``), else
        :data:`DEFAULT_MIN_CYCLE_CONF`.
    filter : str
        ``lowpass`` (zero-phase Butterworth, after the toes' spikes against their ankles are
        replaced, :mod:`gaitlab.filters.despike`; default, see README for the measured errors),
        ``one_euro`` (causal, the paper's) or ``none``.
    cutoff_hz, filter_order : float, int
        Butterworth cut-off and order.
    max_gap_s : float
        Gaps up to this long are interpolated before filtering; longer ones stay NaN.
    one_euro_min_cutoff_hz, one_euro_beta, one_euro_d_cutoff_hz : float
        One-Euro parameters (paper: fc_min = 1.5 Hz, β = 0.15).
    knees : str
        ``shank_depth`` (default): wherever the gait camera's depth shows a shank, its axis is
        fitted there, the ankle put on it and the knee the session's shank length up it
        (:mod:`gaitlab.pose.shank`); the 3D-Stage's ankle and knee elsewhere. ``lifted``: the
        3D-Stage's throughout.
    segment_fit : bool
        After filtering, fit every frame's knees to one thigh and one shank length per session
        (:mod:`gaitlab.filters.segments`). Off by default: with the shipped models it costs knee
        accuracy; with models that pull the knee toward the mean pose it restores most of its
        range of motion (docs/measurements.md, "Pose models").
    event_method : str
        Gait event detector (:mod:`gaitlab.gait.events`).
    hs_correction : str
        How Zeni's early heel strikes are corrected (:func:`gaitlab.gait.events.event_options_for`):
        ``zeni_lead`` (default: by its typical lead; the pose models' heel heights are too noisy
        for the landing) or ``heel_landing`` (the metrics engine's default on motion capture).
    norms : str or None
        Normative reference for the report (a file or a shipped name); ``None`` for the default.
    report_formats : tuple of str
        Which report files to write (empty: none).
    threads : int or None
        ONNX Runtime intra-op threads per model run (default 1, with ``pose_workers`` runs in
        flight).
    decode_threads : int or None
        Image decoding threads (default: one per core, at most 4, on compressed bags; raw bags
        are read in one thread, their images need no decoding).
    batch_size : int
        Frame sets per model call.
    pose_workers : int or None
        Threads running the models on separate batches (default: one per core, each with
        ``threads`` ONNX Runtime threads, default 1).
    overlay_frames : int
        Frame sets drawn with their detected skeleton into ``overlay.png`` (0: none).
    video : bool
        Write ``overlay.mp4``, the whole session with the skeleton and the gait events
        (:mod:`gaitlab.analyze.video`), and its stills for the report.
    language : str or None
        The report's language, ``en``, ``pt`` or ``es`` (:mod:`gaitlab.report.i18n`); ``None``
        takes the environment's locale, else English.
    export_trc : bool
        Also write ``keypoints.trc``: the filtered keypoints as an OpenSim TRC file (m, Y up;
        :func:`gaitlab.mocap.trc.write_trc`), for OpenSim's scaling and inverse kinematics.
    rig_check : bool
        Compare the calibration with the floor each camera sees (:mod:`gaitlab.floor`) and warn
        when they disagree by more than the tolerances below.
    rig_check_height_m, rig_check_angle_deg : float
        The self-check's tolerances on height and on pitch / roll (default 2 cm, 2°).
    """

    model_dir: str | None = None
    calibration: tuple[str, ...] = ()
    posture_from_gait: str | None = None
    profile: str | None = None
    topics: dict[str, str] = field(default_factory=dict)
    single_camera: bool = False
    depth_only: bool = False
    sync_tolerance_s: float | None = None
    conf_threshold: float | None = None
    min_cycle_conf: float | None = None
    filter: str = "lowpass"
    cutoff_hz: float = 6.0
    filter_order: int = 4
    max_gap_s: float = 0.2
    one_euro_min_cutoff_hz: float = 1.5
    one_euro_beta: float = 0.15
    one_euro_d_cutoff_hz: float = 1.0
    knees: str = "shank_depth"
    segment_fit: bool = False
    event_method: str = "zeni"
    hs_correction: str = "zeni_lead"
    norms: str | None = None
    report_formats: tuple[str, ...] = REPORT_FORMATS
    threads: int | None = None
    decode_threads: int | None = None
    batch_size: int = 16
    pose_workers: int | None = None
    overlay_frames: int = 0
    video: bool = False
    language: str | None = None
    export_trc: bool = False
    rig_check: bool = True
    rig_check_height_m: float = 0.02
    rig_check_angle_deg: float = 2.0

    def __post_init__(self) -> None:
        from gaitlab.gait.events import EVENT_METHODS, HS_CORRECTIONS
        from gaitlab.pose.stream import KNEE_METHODS

        if self.filter not in FILTERS:
            raise InputError(f"filter must be one of {', '.join(FILTERS)}, got {self.filter!r}")
        if self.knees not in KNEE_METHODS:
            raise InputError(f"knees must be one of {', '.join(KNEE_METHODS)}, got {self.knees!r}")
        if self.event_method not in EVENT_METHODS:
            raise InputError(
                f"event method must be one of {', '.join(EVENT_METHODS)}, got {self.event_method!r}"
            )
        if self.hs_correction not in HS_CORRECTIONS:
            raise InputError(
                f"hs correction must be one of {', '.join(HS_CORRECTIONS)}, "
                f"got {self.hs_correction!r}"
            )
        if self.min_cycle_conf is not None and not 0.0 <= self.min_cycle_conf <= 1.0:
            raise InputError(f"min_cycle_conf must be in [0, 1], got {self.min_cycle_conf!r}")
        if self.conf_threshold is not None and not 0.0 <= self.conf_threshold <= 1.0:
            raise InputError(f"conf_threshold must be in [0, 1], got {self.conf_threshold!r}")
        if not 0.5 <= self.cutoff_hz <= 14.0:
            raise InputError(f"cutoff_hz must be between 0.5 and 14 Hz, got {self.cutoff_hz!r}")
        if self.filter_order not in (1, 2, 3, 4, 5, 6, 8):
            raise InputError(f"filter_order must be 1–6 or 8, got {self.filter_order!r}")
        if not 0.0 <= self.max_gap_s <= 2.0:
            raise InputError(f"max_gap_s must be between 0 and 2 s, got {self.max_gap_s!r}")
        if not self.one_euro_min_cutoff_hz > 0 or not self.one_euro_d_cutoff_hz > 0:
            raise InputError("One-Euro cut-offs must be positive")
        if self.one_euro_beta < 0:
            raise InputError(f"one_euro_beta must be ≥ 0, got {self.one_euro_beta!r}")
        bad = [f for f in self.report_formats if f not in REPORT_FORMATS]
        if bad:
            raise InputError(
                f"report format must be one of {', '.join(REPORT_FORMATS)}, got {bad[0]!r}"
            )
        for name in ("threads", "decode_threads", "pose_workers"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, int) and value >= 1):
                raise InputError(f"{name} must be an integer ≥ 1, got {value!r}")
        if not (isinstance(self.batch_size, int) and 1 <= self.batch_size <= 1024):
            raise InputError(f"batch_size must be between 1 and 1024, got {self.batch_size!r}")
        if not (isinstance(self.overlay_frames, int) and 0 <= self.overlay_frames <= 50):
            raise InputError(
                f"overlay_frames must be between 0 and 50, got {self.overlay_frames!r}"
            )
        if self.language is not None:
            from gaitlab.report.i18n import resolve_language

            resolve_language(self.language)
        if self.sync_tolerance_s is not None and not 0 < self.sync_tolerance_s <= 1.0:
            raise InputError(
                f"sync_tolerance_s must be in (0, 1] s, got {self.sync_tolerance_s!r}"
            )
        if not 0.0 < self.rig_check_height_m <= 0.5 or not 0.0 < self.rig_check_angle_deg <= 30.0:
            raise InputError(
                "rig check tolerances must be in (0, 0.5] m and (0, 30] degrees, got "
                f"{self.rig_check_height_m!r} m, {self.rig_check_angle_deg!r}°"
            )
        from gaitlab.bags.topics import STREAMS

        known = {*STREAMS, "odom"}
        for key in self.topics:
            if key not in known:
                raise InputError(
                    f"unknown topic override {key!r} (known: {', '.join(sorted(known))})"
                )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of every option."""
        out = dataclasses.asdict(self)
        out["calibration"] = list(self.calibration)
        out["report_formats"] = list(self.report_formats)
        return out

    def fingerprint(self) -> str:
        """SHA-256 of the options that affect results and of :data:`ANALYSIS_REVISION`.

        Threads and batch size are left out: they change no number.
        """
        relevant = {
            k: v for k, v in self.to_dict().items() if k not in _SPEED_ONLY | _WARNINGS_ONLY
        }
        relevant["analysis_revision"] = ANALYSIS_REVISION
        text = json.dumps(relevant, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


# AnalyzeConfig's message prefix → the option of config_from_options (and of the CLI) that sets it
_OPTION_OF_MESSAGE: tuple[tuple[str, str], ...] = (
    ("filter must", "--filter"),
    ("knees must", "--knees"),
    ("event method must", "--event-method"),
    ("hs correction must", "--hs-correction"),
    ("conf_threshold must", "--conf-threshold"),
    ("cutoff_hz must", "--cutoff-hz"),
    ("threads must", "--threads"),
    ("decode_threads must", "--decode-threads"),
    ("batch_size must", "--batch-size"),
    ("overlay_frames must", "--overlay"),
    ("unknown topic override", "--topic"),
)


def parse_topic_overrides(specs: Sequence[str], /) -> dict[str, str]:
    """Topic overrides ``STREAM=TOPIC`` (e.g. ``gait_depth=/lower/depth/image_raw``) as a dict."""
    out: dict[str, str] = {}
    for spec in specs:
        key, sep, topic = spec.partition("=")
        if not sep or not key.strip() or not topic.strip():
            raise InputError(
                "--topic must be STREAM=TOPIC (e.g. gait_depth=/lower/depth/image_raw), "
                f"got {spec!r}"
            )
        out[key.strip()] = topic.strip()
    return out


def config_from_options(
    *,
    model_dir: str | Path | None = None,
    calibration: Sequence[str | Path] = (),
    posture_from_gait: str | Path | None = None,
    profile: str | Path | None = None,
    topic: Sequence[str] = (),
    single_camera: bool = AnalyzeConfig.single_camera,
    depth_only: bool = AnalyzeConfig.depth_only,
    filter: str = AnalyzeConfig.filter,  # the option's name (shadows the builtin here only)
    cutoff_hz: float = AnalyzeConfig.cutoff_hz,
    knees: str = AnalyzeConfig.knees,
    segment_fit: bool = AnalyzeConfig.segment_fit,
    conf_threshold: float | None = None,
    event_method: str = AnalyzeConfig.event_method,
    hs_correction: str = AnalyzeConfig.hs_correction,
    norms: str | None = None,
    report: bool = True,
    pdf: bool = True,
    threads: int | None = None,
    decode_threads: int | None = None,
    batch_size: int = AnalyzeConfig.batch_size,
    overlay: int = AnalyzeConfig.overlay_frames,
    rig_check: bool = AnalyzeConfig.rig_check,
    rig_check_cm: float = 100.0 * AnalyzeConfig.rig_check_height_m,
    rig_check_deg: float = AnalyzeConfig.rig_check_angle_deg,
    video: bool = AnalyzeConfig.video,
    language: str | None = None,
    export_trc: bool = AnalyzeConfig.export_trc,
) -> AnalyzeConfig:
    """The :class:`AnalyzeConfig` of the options ``gaitlab analyze`` and ``gaitlab batch`` share.

    Parameters
    ----------
    model_dir, calibration, posture_from_gait, profile : path-like
        As :class:`AnalyzeConfig` (paths may be :class:`~pathlib.Path`).
    topic : sequence of str
        Topic overrides, each ``STREAM=TOPIC`` with STREAM one of ``posture_color``,
        ``posture_depth``, ``gait_color``, ``gait_depth``, ``odom``.
    single_camera, depth_only, filter, cutoff_hz, conf_threshold, event_method, norms : optional
        As :class:`AnalyzeConfig`.
    knees, segment_fit, hs_correction : optional
        As :class:`AnalyzeConfig`.
    report, pdf : bool
        Write the report (``report.html``), and ``report.pdf`` with it.
    threads, decode_threads, batch_size : optional
        As :class:`AnalyzeConfig`.
    overlay : int
        Frame sets drawn into ``overlay.png`` (``AnalyzeConfig.overlay_frames``).
    rig_check, rig_check_cm, rig_check_deg : optional
        The rig self-check and its tolerances, cm and degrees (``AnalyzeConfig.rig_check``,
        ``rig_check_height_m``, ``rig_check_angle_deg``).
    video, language, export_trc : optional
        As :class:`AnalyzeConfig`.

    Returns
    -------
    AnalyzeConfig

    Raises
    ------
    InputError
        A bad value, the message starting with the option that gave it (``--filter: …``).
    """
    formats: tuple[str, ...] = REPORT_FORMATS if pdf else ("html",)
    try:
        return AnalyzeConfig(
            model_dir=str(model_dir) if model_dir is not None else None,
            calibration=tuple(str(p) for p in calibration),
            posture_from_gait=str(posture_from_gait) if posture_from_gait is not None else None,
            profile=str(profile) if profile is not None else None,
            topics=parse_topic_overrides(topic),
            single_camera=single_camera,
            depth_only=depth_only,
            filter=filter,
            cutoff_hz=cutoff_hz,
            knees=knees,
            segment_fit=segment_fit,
            conf_threshold=conf_threshold,
            event_method=event_method,
            hs_correction=hs_correction,
            norms=norms,
            report_formats=formats if report else (),
            threads=threads,
            decode_threads=decode_threads,
            batch_size=batch_size,
            overlay_frames=overlay,
            rig_check=rig_check,
            rig_check_height_m=rig_check_cm / 100.0,
            rig_check_angle_deg=rig_check_deg,
            video=video,
            language=language,
            export_trc=export_trc,
        )
    except InputError as err:
        message = str(err)
        option = next((o for prefix, o in _OPTION_OF_MESSAGE if message.startswith(prefix)), None)
        if option is None:
            raise
        raise InputError(f"{option}: {message}") from err
