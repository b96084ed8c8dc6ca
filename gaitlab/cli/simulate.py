"""``gaitlab simulate`` and ``gaitlab demo``: simulated walker sessions with ground truth."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from gaitlab.cli._app import app
from gaitlab.errors import InputError

# Scenario field → the CLI option that sets it, so validation messages name the option.
_OPTION_OF_FIELD = {
    "seed": "--seed",
    "duration_s": "--duration",
    "speed_m_s": "--speed",
    "height_m": "--height",
    "mass_kg": "--mass",
    "body_width": "--body-width",
    "path": "--path",
    "turn_radius_m": "--turn-radius",
    "impaired_side": "--impaired-side",
    "walker_distance_m": "--walker-distance",
    "rig_variation": "--rig-variation",
    "distance_drift_m": "--distance-drift",
    "speed_drift": "--speed-drift",
    "stride_variability": "--stride-variability",
    "fps": "--fps",
    "stamp_jitter_ms": "--stamp-jitter",
    "camera_offset_ms": "--camera-offset",
    "drop_rate": "--drop-rate",
    "motion_file": "--motion",
    "motion_markers": "--markers",
    "impairment": "--impairment",
}

_STORAGES = ("mcap", "sqlite3")


def _scenario(params: dict[str, Any], impairments: list[str] | None) -> Any:
    from gaitlab.simulate.scenario import Scenario, parse_impairments

    fields = {k: v for k, v in params.items() if v is not None}
    fields["impairments"] = parse_impairments(impairments)
    try:
        return Scenario(**fields)
    except InputError as err:
        msg = str(err)
        for name, option in _OPTION_OF_FIELD.items():
            if msg.startswith(name + " ") or msg.startswith(f"unknown {name}"):
                raise InputError(f"{option}: {msg}") from err
        raise


def _rig(posture_height: float | None, posture_pitch: float | None, gait_height: float | None,
         gait_pitch: float | None) -> Any:
    from gaitlab.calibration import default_rig

    checks = (
        ("--posture-height", posture_height, 0.3, 2.5),
        ("--gait-height", gait_height, 0.1, 1.5),
        ("--posture-pitch", posture_pitch, -80.0, 80.0),
        ("--gait-pitch", gait_pitch, -85.0, 45.0),
    )
    for option, value, low, high in checks:
        if value is not None and not low <= value <= high:
            raise InputError(f"{option} must be between {low} and {high}, got {value}")
    given = {
        "posture_height_m": posture_height,
        "posture_pitch_deg": posture_pitch,
        "gait_height_m": gait_height,
        "gait_pitch_deg": gait_pitch,
    }
    chosen = {k: v for k, v in given.items() if v is not None}
    # No mounting option: each session draws its own rig around the ASBGo mounting.
    return default_rig(**chosen) if chosen else None


def _image_size(spec: str | None) -> tuple[int, int] | None:
    if spec is None:
        return None
    w, sep, h = spec.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = (0, 0)
    if not sep or not (16 <= size[0] <= 4096 and 16 <= size[1] <= 4096):
        raise InputError(f"--image-size must be WIDTHxHEIGHT with 16–4096 px each, got {spec!r}")
    return size


def _impairments(sc: Any) -> str:
    """The impairments with their side: the stiff knee and the asymmetry are one side's."""
    from gaitlab.simulate.scenario import SIDED_IMPAIRMENTS

    if not sc.impairments:
        return "none"
    return ", ".join(
        f"{k}={v:g}" + (f" ({sc.impaired_side})" if k in SIDED_IMPAIRMENTS else "")
        for k, v in sc.impairments.items()
    )


def _summary(truth: Any, elapsed_s: float | None = None) -> list[str]:
    """Lines describing a simulated session (for the console)."""
    sc = truth.scenario
    meta = truth.meta
    cycles = truth.cycles
    events = truth.events
    lines = [
        f"bag            {truth.bag_path} ({meta['format']}, "
        f"{'compressed' if meta['compressed'] else 'raw'} images "
        f"{meta['image_size'][0]}×{meta['image_size'][1]})",
        f"ground truth   {truth.truth_dir}",
        f"subject        {sc.height_m:.2f} m, speed {sc.speed_m_s:.2f} m/s, path {sc.path}, "
        f"impairments {_impairments(sc)}",
        f"frames         {meta['frame_slots']} frame slots over "
        f"{truth.time_s[-1] - truth.time_s[0]:.1f} s at {sc.fps:g} fps (seed {sc.seed}"
        + (f", subject seed {sc.subject_seed})" if sc.subject_seed is not None else ")"),
        f"gait events    {len(events)} ({int((events['kind'] == 'heel_strike').sum())} heel "
        f"strikes), {len(cycles)} true cycles",
    ]
    if len(cycles) and "cadence_steps_per_min" in cycles:
        lines.append(f"true cadence   {cycles['cadence_steps_per_min'].mean():.1f} steps/min")
    else:
        hs = np.sort(events.loc[events["kind"] == "heel_strike", "time_s"].to_numpy())
        if len(hs) >= 2:
            lines.append(f"true cadence   {60.0 * (len(hs) - 1) / (hs[-1] - hs[0]):.1f} steps/min")
        else:
            lines.append("true cadence   n/a (fewer than two heel strikes)")
    if elapsed_s is not None:
        lines.append(f"time           {elapsed_s:.1f} s")
    return lines


@app.command()
def simulate(
    out: Annotated[Path, typer.Argument(help="Output bag: OUT.bag (ROS1) or folder OUT (--ros2).")],
    duration: Annotated[float | None, typer.Option(help="Recording length, s (1–3600).")] = None,
    speed: Annotated[float | None, typer.Option(help="Walking speed, m/s (0.1–1.5).")] = None,
    height: Annotated[float | None, typer.Option(help="Subject height, m (1.45–2.00).")] = None,
    mass: Annotated[float | None, typer.Option(help="Body mass, kg (default: from the seed).")
                    ] = None,
    body_width: Annotated[float | None, typer.Option(help="Scale of body widths (0.7–1.4).")
                          ] = None,
    path: Annotated[str | None, typer.Option(help="straight, left or right.")] = None,
    turn_radius: Annotated[float | None, typer.Option(help="Cornering radius, m.")] = None,
    impairment: Annotated[
        list[str] | None,
        typer.Option(help="name[=magnitude in 0–1], repeatable: stiff_knee, forward_lean, "
                     "lateral_lean, shuffling, asymmetry, wide_base."),
    ] = None,
    impaired_side: Annotated[str | None, typer.Option(help="left or right.")] = None,
    walker_distance: Annotated[float | None, typer.Option(
        help="Mean distance posture camera → pelvis, m.")] = None,
    distance_drift: Annotated[float | None, typer.Option(help="Drift of that distance, m.")
                              ] = None,
    speed_drift: Annotated[float | None, typer.Option(help="Relative drift of the speed.")
                           ] = None,
    stride_variability: Annotated[float | None, typer.Option(
        help="Coefficient of variation of stride time.")] = None,
    fps: Annotated[float | None, typer.Option(help="Camera frame rate, Hz.")] = None,
    stamp_jitter: Annotated[float | None, typer.Option(help="Stamp jitter (std), ms.")] = None,
    camera_offset: Annotated[float | None, typer.Option(
        help="Constant offset of the gait camera's stamps, ms.")] = None,
    drop_rate: Annotated[float | None, typer.Option(help="Fraction of images dropped.")] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of every random choice.")] = None,
    subject_seed: Annotated[int | None, typer.Option(
        help="Seed of the subject's own body, clothing and walking style, apart from the "
        "visit's (--seed): the visits of one simulated patient share it.")] = None,
    motion: Annotated[Path | None, typer.Option(
        help="Recorded motion (C3D, OpenSim TRC or BVH) driving the body.")] = None,
    markers: Annotated[Path | None, typer.Option(
        "--markers", help="Marker mapping for --motion (TOML or JSON: keypoint = \"MARKER\" "
        "or \"mid(A, B)\"); overrides the recognised marker set.")] = None,
    compressed: Annotated[bool, typer.Option(
        help="JPEG colour and compressedDepth PNG depth.")] = False,
    ros2: Annotated[bool, typer.Option(help="Write a ROS2 bag folder.")] = False,
    storage: Annotated[str, typer.Option(help="ROS2 storage: mcap or sqlite3.")] = "mcap",
    posture_height: Annotated[float | None, typer.Option(
        help="Posture camera mounting height, m.")] = None,
    posture_pitch: Annotated[float | None, typer.Option(
        help="Posture camera tilt, deg (positive looks up).")] = None,
    gait_height: Annotated[float | None, typer.Option(help="Gait camera mounting height, m.")
                           ] = None,
    gait_pitch: Annotated[float | None, typer.Option(
        help="Gait camera tilt, deg (negative looks down).")] = None,
    rig_variation: Annotated[float | None, typer.Option(
        help="Scale 0-1 of the per-session mounting variation (0: the nominal ASBGo rig); "
        "ignored when a mounting option is given.")] = None,
    image_size: Annotated[str | None, typer.Option(
        help="Render smaller images, WIDTHxHEIGHT (quick looks, tests); default 640x480.")
    ] = None,
    odometry: Annotated[bool, typer.Option(
        "--odometry/--no-odometry", help="Write the walker's odometry on /odom.")] = True,
    workers: Annotated[int | None, typer.Option(help="Rendering processes (default: CPUs).")
                       ] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing output.")] = False,
    quiet: Annotated[bool, typer.Option(help="No progress bar or summary.")] = False,
) -> None:
    """Simulate a walker session: a ROS bag of both RGB-D cameras and its ground truth."""
    import time

    from gaitlab.simulate.session import simulate_session

    if storage not in _STORAGES:
        raise InputError(f"--storage must be one of {', '.join(_STORAGES)}, got {storage!r}")
    if not ros2 and storage != "mcap":
        raise InputError("--storage needs --ros2 (ROS1 bags have a single storage format)")
    if motion is not None and not motion.is_file():
        raise InputError(f"--motion: motion file {motion} does not exist or is not a file")
    scenario = _scenario(
        {
            "duration_s": duration, "speed_m_s": speed, "height_m": height, "mass_kg": mass,
            "body_width": body_width, "path": path, "turn_radius_m": turn_radius,
            "impaired_side": impaired_side, "walker_distance_m": walker_distance,
            "distance_drift_m": distance_drift, "speed_drift": speed_drift,
            "stride_variability": stride_variability, "fps": fps,
            "stamp_jitter_ms": stamp_jitter, "camera_offset_ms": camera_offset,
            "drop_rate": drop_rate, "seed": seed, "subject_seed": subject_seed,
            "rig_variation": rig_variation,
            "motion_file": str(motion) if motion is not None else None,
            "motion_markers": str(markers) if markers is not None else None,
        },
        impairment,
    )
    rig = _rig(posture_height, posture_pitch, gait_height, gait_pitch)
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    t0 = time.perf_counter()
    truth = simulate_session(
        out,
        scenario,
        fmt=storage if ros2 else "ros1",
        compressed=compressed,
        overwrite=overwrite,
        odometry=odometry,
        workers=workers,
        progress=not quiet,
        rig=rig,
        render_size=_image_size(image_size),
    )
    if not quiet:
        for line in _summary(truth, time.perf_counter() - t0):
            typer.echo(line)
