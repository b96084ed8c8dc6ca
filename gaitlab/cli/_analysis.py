"""The analysis options of ``gaitlab analyze`` and ``gaitlab batch``, declared once.

:func:`analysis_options` gives a command every option of
:func:`gaitlab.analyze.config.config_from_options` and hands the command the resulting
``AnalyzeConfig`` as its ``config`` parameter, so both commands take the same options with the
same names, defaults and help, and build their configuration the same way.
"""

import functools
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from gaitlab.analyze.config import config_from_options

__all__ = ["ANALYSIS_OPTIONS", "analysis_options"]

_F = TypeVar("_F", bound=Callable[..., Any])

_CONFIG = "config"


_DEFAULTS = inspect.signature(config_from_options).parameters


def _option(
    name: str, annotation: Any, *decls: str, help: str, default: Any = inspect.Parameter.empty,
    **more: Any,
) -> inspect.Parameter:
    """A keyword of :func:`config_from_options` as a typer option, with its default."""
    return inspect.Parameter(
        name,
        inspect.Parameter.KEYWORD_ONLY,
        default=_DEFAULTS[name].default if default is inspect.Parameter.empty else default,
        annotation=Annotated[annotation, typer.Option(*decls, help=help, **more)],
    )


# One entry per keyword of config_from_options, in the order --help lists them; each default is
# config_from_options' own (so AnalyzeConfig's), except where typer needs another spelling of
# "not given" (None for a repeatable option).
ANALYSIS_OPTIONS: tuple[inspect.Parameter, ...] = (
    _option("model_dir", Path | None,
            help="Folder with pose2d.onnx and lift3d.onnx (default: the shipped models)."),
    _option("calibration", list[Path] | None, metavar="<file>", default=None,
            help="Calibration file overriding the bag's camera_info and /tf_static "
            "(repeatable: a Smart Walker Database intrinsic + extrinsic pair)."),
    _option("posture_from_gait", Path | None, metavar="<file>",
            help="With no /tf_static and no calibration file: the measured gait → posture "
            "camera transform (the recorder's extrinsics.json, a Smart Walker Database "
            "extrinsic file or a gaitlab calibration); the gait camera's pose comes from its "
            "floor, the posture camera's through this (default: the documented mounting)."),
    _option("profile", Path | None, help="Topic profile file (TOML or JSON)."),
    _option("topic", list[str] | None, metavar="<stream=topic>", default=None,
            help="Topic override STREAM=TOPIC (repeatable); STREAM in posture_color, "
            "posture_depth, gait_color, gait_depth, odom."),
    _option("single_camera", bool, "--single-camera",
            help="Accept a bag with one camera only: the half of the body that camera sees is "
            "analysed, the other half is left out."),
    _option("depth_only", bool, "--depth-only", help="Ignore the colour streams."),
    _option("filter", str, "--filter",
            help="Temporal filter: lowpass (zero-phase Butterworth, after the toes' spikes "
            "against their ankles are replaced), one_euro (causal) or none."),
    _option("cutoff_hz", float, help="Butterworth cut-off, Hz."),
    _option("knees", str, "--knees",
            help="Where the knees come from: shank_depth (each shank's axis measured in the gait "
            "camera's depth; the ankle put on it, the knee a shank length up it), lifted (the "
            "3D-Stage's) or leg_depth (also the thigh in the posture camera's depth: the knee "
            "where thigh and shank meet; experimental, docs/measurements.md)."),
    _option("segment_fit", bool, "--segment-fit/--no-segment-fit",
            help="Fit the knees to one thigh and one shank length per session (for models that "
            "pull the knee toward the mean pose)."),
    _option("conf_threshold", float | None,
            help="One 2D confidence threshold for every keypoint: below it a keypoint is a gap "
            "(default: the model's, per keypoint where its contract has them)."),
    _option("event_method", str,
            help="Gait event method: zeni, velocity or zeni+velocity."),
    _option("hs_correction", str,
            help="Heel-strike correction of the zeni method: zeni_lead (its typical 37 ms "
            "lead) or heel_landing (each heel's landing, for marker-clean heels)."),
    _option("norms", str | None,
            help="Normative reference for the report (file or shipped name)."),
    _option("report", bool, help="Write report.html (and report.pdf)."),
    _option("pdf", bool, help="Write report.pdf as well as report.html."),
    _option("threads", int | None,
            help="ONNX Runtime threads per model run (default: analyze 1, with one run per "
            "core in flight; batch: cores / jobs per session)."),
    _option("decode_threads", int | None,
            help="Image decoding threads (default: one per core, at most 4, on compressed bags; "
            "1 on raw bags)."),
    _option("batch_size", int, help="Frame sets per model call."),
    _option("overlay", int,
            help="Draw the detected skeleton on N frame sets into overlay.png (0: none)."),
    _option("rig_check", bool, "--rig-check/--no-rig-check",
            help="Compare the calibration with the floor each camera sees and warn when they "
            "disagree (docs/floor-calibration.md)."),
    _option("rig_check_cm", float,
            help="Rig self-check: largest height difference, cm."),
    _option("rig_check_deg", float,
            help="Rig self-check: largest pitch or roll difference, degrees."),
    _option("video", bool, "--video",
            help="Write overlay.mp4: the whole session with the skeleton and the gait events "
            "(needs gaitlab[video])."),
    _option("language", str | None, "--language", metavar="<pt|es|en>",
            help="Language of the report (default: the environment's locale, else English)."),
    _option("export_trc", bool, "--export-trc",
            help="Also write keypoints.trc: the keypoints as an OpenSim TRC file (m, Y up)."),
)
"""The typer parameters of the shared options (keyword names of ``config_from_options``)."""


def analysis_options(command: _F) -> _F:
    """Give ``command`` the analysis options in place of its ``config`` parameter.

    ``command`` declares ``config`` (an ``AnalyzeConfig``) among its own typer parameters; the
    returned command takes :data:`ANALYSIS_OPTIONS` there instead and calls ``command`` with
    ``config=config_from_options(...)`` of them.
    """
    own = inspect.signature(command).parameters
    if _CONFIG not in own:
        raise TypeError(f"{command.__name__} has no {_CONFIG!r} parameter for the analysis options")
    names = [p.name for p in ANALYSIS_OPTIONS]
    clash = sorted(set(names) & set(own))
    if clash:
        raise TypeError(f"{command.__name__} declares analysis options itself: {', '.join(clash)}")
    params: list[inspect.Parameter] = []
    for p in own.values():
        if p.name == _CONFIG:
            params.extend(ANALYSIS_OPTIONS)
        else:
            params.append(p.replace(kind=inspect.Parameter.KEYWORD_ONLY))

    @functools.wraps(command)
    def with_config(**kwargs: Any) -> Any:
        options = {name: kwargs.pop(name) for name in names}
        for name in ("calibration", "topic"):  # typer gives None for a repeatable option not given
            options[name] = options[name] or ()
        return command(**kwargs, config=config_from_options(**options))

    signature = inspect.Signature(params, return_annotation=inspect.Signature.empty)
    with_config.__signature__ = signature  # type: ignore[attr-defined]
    with_config.__annotations__ = {p.name: p.annotation for p in params}
    return with_config  # type: ignore[return-value]
