"""``gaitlab analyze``: a recorded session in, the session folder (trajectories → report) out."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gaitlab.cli._app import app
from gaitlab.errors import InputError


def _parse_topics(specs: list[str] | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for spec in specs or []:
        key, sep, topic = spec.partition("=")
        if not sep or not topic:
            raise InputError(
                f"--topic must be STREAM=TOPIC (e.g. gait_depth=/lower/depth/image_raw), got {spec!r}"
            )
        out[key.strip()] = topic.strip()
    return out


@app.command()
def analyze(
    session: Annotated[Path, typer.Argument(help="ROS1 .bag, ROS2 bag folder or Smart Walker Database trial folder.")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Session folder to write (default: SESSION.gaitlab beside the input).")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing session folder.")] = False,
    model_dir: Annotated[Path | None, typer.Option(help="Folder with pose2d.onnx and lift3d.onnx (default: the shipped models).")] = None,
    calibration: Annotated[list[Path] | None, typer.Option(help="Calibration file overriding the bag's (repeatable: SWDB intrinsic + extrinsic).")] = None,
    profile: Annotated[Path | None, typer.Option(help="Topic profile file (TOML or JSON).")] = None,
    topic: Annotated[list[str] | None, typer.Option(help="Topic override STREAM=TOPIC; STREAM in posture_color, posture_depth, gait_color, gait_depth, odom.")] = None,
    single_camera: Annotated[bool, typer.Option(help="Analyse a bag with one camera only (the other half of the body is missing).")] = False,
    depth_only: Annotated[bool, typer.Option(help="Ignore the colour streams.")] = False,
    filter_name: Annotated[str, typer.Option("--filter", help="Temporal filter: lowpass (zero-phase Butterworth), one_euro or none.")] = "lowpass",
    cutoff_hz: Annotated[float, typer.Option(help="Butterworth cut-off, Hz.")] = 6.0,
    conf_threshold: Annotated[float | None, typer.Option(help="Keypoints below this 2D confidence become gaps (default: the model's recommendation, else 0.01).")] = None,
    event_method: Annotated[str, typer.Option(help="Gait event method: zeni, velocity or zeni+velocity.")] = "zeni",
    norms: Annotated[str | None, typer.Option(help="Normative reference for the report (file or shipped name).")] = None,
    report: Annotated[bool, typer.Option(help="Write report.html and report.pdf.")] = True,
    pdf: Annotated[bool, typer.Option(help="Write report.pdf as well as report.html.")] = True,
    patient_id: Annotated[str | None, typer.Option(help="Patient identifier or pseudonym for the report.")] = None,
    session_date: Annotated[str | None, typer.Option(help="Session date (YYYY-MM-DD) for the report.")] = None,
    threads: Annotated[int | None, typer.Option(help="ONNX Runtime threads (default: cores − 1).")] = None,
    decode_threads: Annotated[int | None, typer.Option(help="Image decoding threads (default 1).")] = None,
    batch_size: Annotated[int, typer.Option(help="Frame sets per model call.")] = 16,
    overlay: Annotated[int, typer.Option(help="Draw the detected skeleton on N frame sets into overlay.png (0: none).")] = 0,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Analyse a recorded walker session: 3D trajectories, gait metrics and the report."""
    from gaitlab.analyze import AnalyzeConfig, analyze_session

    formats: tuple[str, ...] = ("html", "pdf") if pdf else ("html",)
    config = AnalyzeConfig(
        model_dir=str(model_dir) if model_dir else None,
        calibration=tuple(str(p) for p in calibration or ()),
        profile=str(profile) if profile else None,
        topics=_parse_topics(topic),
        single_camera=single_camera,
        depth_only=depth_only,
        filter=filter_name,
        cutoff_hz=cutoff_hz,
        conf_threshold=conf_threshold,
        event_method=event_method,
        norms=norms,
        report_formats=formats if report else (),
        threads=threads,
        decode_threads=decode_threads,
        batch_size=batch_size,
        overlay_frames=overlay,
    )
    metadata = {"patient_id": patient_id, "session_date": session_date}
    result = analyze_session(
        session, out, config=config, overwrite=overwrite, progress=not quiet, metadata=metadata
    )
    run = result.run
    typer.echo(
        f"{result.out_dir}: {run['frame_sets']['analysed']} frame sets, "
        f"{run['throughput_frame_sets_s']:.1f} frame sets/s"
    )
    if result.warnings:  # each was logged as it arose
        typer.echo(f"{len(result.warnings)} warning(s), listed in {result.out_dir / 'run.json'}")
