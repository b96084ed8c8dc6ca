"""``gaitlab metrics``: gait events, cycles, curves and summary from trajectories or mocap files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from gaitlab.cli._app import app

RECORDING_SUFFIXES = (".bag", ".mcap", ".db3")
"""Recordings of the walker, which ``gaitlab analyze`` reads (not the metrics engine)."""


def _find_input(path: Path) -> Path:
    """A trajectory CSV or C3D file; a session or truth folder gives its trajectory table."""
    from gaitlab.errors import InputError

    if path.is_dir():
        from gaitlab import layout
        from gaitlab.simulate.truth import TRAJECTORIES_FILE

        for name in (layout.TRAJECTORIES, TRAJECTORIES_FILE):
            if (path / name).is_file():
                return path / name
        raise InputError(
            f"folder {path} has no trajectories.csv (session) or trajectories_walker.csv "
            "(simulator truth)"
        )
    if not path.exists():
        raise InputError(
            f"input {path} does not exist (expected a trajectory CSV, a C3D, TRC or BVH file)"
        )
    if path.suffix.lower() in RECORDING_SUFFIXES:
        raise InputError(
            f"{path} is a recording: `gaitlab analyze {path}` measures it (metrics reads a "
            "trajectory CSV, a session folder or a C3D, TRC or BVH file)"
        )
    return path


def _write_folder(result: Any, out_dir: Path) -> None:
    """Write the metrics folder whole (checked by ``check_output_path`` before the analysis)."""
    from gaitlab.io.atomic import atomic_path

    with atomic_path(out_dir, directory=True) as tmp:
        result.write(tmp, overwrite=True)


def _write_partial(err: Exception, out_dir: Path) -> None:
    """A failed run's partial tables, when it has them: written whole, then said in the error.

    Raises
    ------
    MetricsError
        ``err``'s message with where the partial tables went; returns when there are none.
    """
    from gaitlab.errors import MetricsError

    partial = getattr(err, "partial", None)
    if partial is None:
        return
    _write_folder(partial, out_dir)
    raise MetricsError(f"{err} (partial tables written to {out_dir})") from err


def _session_hs_correction(source: Path) -> str | None:
    """The heel-strike correction an analyze session was measured with (its run.json), if any."""
    from gaitlab import layout
    from gaitlab.run_record import RunRecord

    if source.name != layout.TRAJECTORIES:
        return None
    run = RunRecord.try_read(source.parent)
    return None if run is None else run.hs_correction


def _check_trials(sources: list[Path], *, out: Path | None, options: dict[str, Any]) -> None:
    """Several inputs are the motion-capture trials of one visit: refuse what does not fit."""
    from gaitlab.errors import InputError
    from gaitlab.gait.motion import MOTION_SUFFIXES

    for path in sources:
        if path.suffix.lower() not in MOTION_SUFFIXES:
            raise InputError(
                f"{path}: several inputs are the motion-capture trials of one visit "
                f"({', '.join(MOTION_SUFFIXES)}); a trajectory table or folder is measured alone"
            )
    for name, value in options.items():
        if value is not None:
            raise InputError(f"{name} applies to one input file, not {len(sources)} trials")
    if out is None:
        raise InputError(
            f"--out is needed with {len(sources)} trials (one folder for the visit's summary)"
        )


def _echo_events(summary: dict[str, Any]) -> None:
    """Say where the trials' events came from when they differ.

    One source (the file's labels, or detected) is said by the warnings already logged.
    """
    if summary.get("events_source") == "mixed":
        by_trial = ", ".join(f"{t['trial']}: {t['events_source']}" for t in summary["trials"])
        typer.echo(f"events: {by_trial}")


@app.command()
def metrics(
    sources: list[Path] = typer.Argument(  # noqa: B008
        ...,
        metavar="SOURCE",
        help="Trajectory table (CSV), motion-capture file (C3D, OpenSim TRC, BVH), or a "
        "session / simulator-truth folder; several motion-capture files: the trials of one "
        "visit, pooled into one summary (cycles.csv's trial column names each cycle's file).",
    ),
    markers: Path | None = typer.Option(  # noqa: B008
        None,
        "--markers",
        help='Marker mapping (TOML or JSON: keypoint = "MARKER" or "mid(A, B)") for a '
        "motion-capture file; overrides the recognised marker set.",
    ),
    show_markers: bool = typer.Option(
        False,
        "--show-markers",
        help="Print the recognised marker set, what each keypoint is built from and what is "
        "missing, then stop.",
    ),
    bvh_scale: float | None = typer.Option(
        None,
        "--bvh-scale",
        help="Metres per BVH file unit (default: the unit that gives the rest-pose leg an "
        "adult's length: m, cm, mm, inches or CMU units).",
    ),
    bvh_up: str | None = typer.Option(
        None,
        "--bvh-up",
        help="The BVH file's vertical axis, x, y or z (default: the rest-pose leg's).",
    ),
    out: Path | None = typer.Option(  # noqa: B008
        None, "--out", "-o", help="Output folder (default: SOURCE's name + '.metrics' beside it)."
    ),
    odometry: Path | None = typer.Option(  # noqa: B008
        None, help="CSV with time_s and linear_x_m_s (walker odometry) for speed and stride."
    ),
    event_method: str = typer.Option(
        "zeni", help="Event detector: zeni, velocity or zeni+velocity."
    ),
    events: str = typer.Option(
        "auto",
        "--events",
        help="A motion file's gait events: auto (the file's labelled foot strikes and foot "
        "offs when they form a cycle on both sides, else detected), file (the labels) or "
        "detect (the detector). With the labels, the detector's agreement is in summary.json.",
    ),
    hs_correction: str | None = typer.Option(
        None,
        help="Heel-strike correction: heel_landing (the engine's, for markers) or zeni_lead "
        "(Zeni moved by its typical lead, for pose estimates). Default: an analyze session's "
        "own (run.json), else heel_landing.",
    ),
    min_cycles: int = typer.Option(2, min=1, help="Fewest valid cycles for a summary."),
    export_c3d: Path | None = typer.Option(  # noqa: B008
        None, help="Also write the keypoints and detected events as a C3D file."
    ),
    export_trc: Path | None = typer.Option(  # noqa: B008
        None, help="Also write the keypoints as an OpenSim TRC file (m, Y up, Pose2Sim layout)."
    ),
    overwrite: bool = typer.Option(False, help="Replace existing outputs."),
) -> None:
    """Compute gait events, cycles, curves and a summary of a walk.

    Writes events.csv, cycles.csv, curves.csv and summary.json. Events are on the input's own
    time base (a C3D's: the time of its events). A motion-capture file's marker set (Plug-in
    Gait, CGM 2.x, Helen Hayes, CAST / IOR, Codamotion, Xsens MVN, Theia3D, Pose2Sim, OpenCap)
    or BVH naming is recognised from its labels; --markers maps any other. A C3D's labelled
    events form the cycles by default (--events). Several motion files are one visit's trials:
    each is measured on its own, the summary is over all their cycles. With fewer valid cycles
    than --min-cycles the partial tables are still written, with summary.json saying so, and the
    command fails.
    """
    from gaitlab.errors import InputError
    from gaitlab.gait.lab_events import EVENTS_MODES

    if events not in EVENTS_MODES:
        raise InputError(f"--events must be one of {', '.join(EVENTS_MODES)}, got {events!r}")
    if len(sources) > 1:
        _metrics_of_trials(
            [_find_input(p) for p in sources],
            out=out,
            markers=markers,
            show_markers=show_markers,
            event_method=event_method,
            hs_correction=hs_correction,
            events=events,
            min_cycles=min_cycles,
            overwrite=overwrite,
            single={
                "--odometry": odometry,
                "--export-c3d": export_c3d,
                "--export-trc": export_trc,
                "--bvh-scale": bvh_scale,
                "--bvh-up": bvh_up,
            },
        )
        return
    source = _find_input(sources[0])
    _check_single_options(source, markers=markers, show_markers=show_markers,
                          bvh_scale=bvh_scale, bvh_up=bvh_up, events=events)
    if show_markers:
        _show_markers(source, markers=markers, bvh_scale=bvh_scale, bvh_up=bvh_up)
        return
    out_dir = out if out is not None else source.with_name(source.stem + ".metrics")
    _refuse_outputs(source, out_dir, markers=markers, odometry=odometry,
                    exports=((export_c3d, "C3D file"), (export_trc, "TRC file")),
                    overwrite=overwrite)
    result, time_s, keypoints = _measure(
        source, out_dir, markers=markers, bvh_scale=bvh_scale, bvh_up=bvh_up,
        odometry=odometry, event_method=event_method, hs_correction=hs_correction,
        events=events, min_cycles=min_cycles,
        keep_keypoints=export_c3d is not None or export_trc is not None,
    )
    if export_c3d is not None and time_s is not None:
        from gaitlab.mocap.c3d import even_rate_hz

        even_rate_hz(time_s, what=f"C3D ({export_c3d}; a C3D holds evenly spaced frames)")
    _write_folder(result, out_dir)
    if time_s is not None and keypoints is not None:
        _write_exports(result, time_s, keypoints, export_c3d=export_c3d, export_trc=export_trc,
                       overwrite=overwrite)
    _echo_summary(result.summary, out_dir)
    # result.warnings were logged as they arose (WARNING level, on stderr).


def _check_single_options(
    source: Path, /, *, markers: Path | None, show_markers: bool, bvh_scale: float | None,
    bvh_up: str | None, events: str,
) -> None:
    """Refuse options that do not apply to this one input (one line naming them)."""
    from gaitlab.errors import InputError
    from gaitlab.gait.motion import MOTION_SUFFIXES

    is_mocap = source.suffix.lower() in MOTION_SUFFIXES
    if (markers is not None or show_markers) and not is_mocap:
        raise InputError(
            f"--markers / --show-markers apply to a motion-capture file "
            f"({', '.join(MOTION_SUFFIXES)}), not {source}"
        )
    if (bvh_scale is not None or bvh_up is not None) and source.suffix.lower() != ".bvh":
        raise InputError(f"--bvh-scale / --bvh-up apply to a BVH file, not {source}")
    if events == "file" and not is_mocap:
        raise InputError(
            f"--events file uses a motion-capture file's labelled events "
            f"({', '.join(MOTION_SUFFIXES)}); {source} has none (use --events detect)"
        )


def _show_markers(
    source: Path, /, *, markers: Path | None, bvh_scale: float | None, bvh_up: str | None
) -> None:
    """``--show-markers``: what was recognised in a motion file, and what is missing."""
    from gaitlab.gait.motion import describe, read_motion
    from gaitlab.mocap.mapping import read_mapping_file

    mapping = read_mapping_file(markers) if markers is not None else None
    shown = read_motion(source, mapping=mapping, bvh_scale_m=bvh_scale, bvh_up_axis=bvh_up)
    for line in describe(shown):
        typer.echo(line)


def _refuse_outputs(
    source: Path, out_dir: Path, /, *, markers: Path | None, odometry: Path | None,
    exports: tuple[tuple[Path | None, str], ...], overwrite: bool,
) -> None:
    """Refuse every output that would lose something, before any table is computed."""
    from gaitlab.io.atomic import check_output_path

    inputs = [p for p in (source, markers, odometry) if p is not None]
    check_output_path(
        out_dir, overwrite=overwrite, what="metrics folder", folder=True, inputs=inputs
    )
    for export, what in exports:
        if export is not None:
            check_output_path(export, overwrite=overwrite, what=what, file=True, inputs=inputs)


def _measure(
    source: Path, out_dir: Path, /, *, markers: Path | None, bvh_scale: float | None,
    bvh_up: str | None, odometry: Path | None, event_method: str, hs_correction: str | None,
    events: str, min_cycles: int, keep_keypoints: bool,
) -> tuple[Any, Any, Any]:
    """The metrics of one input; the partial tables written (and said) when too few cycles.

    Returns ``(result, time_s, keypoints)``: the keypoints for the exports (a motion file's
    always, a table's with ``keep_keypoints``), else None.
    """
    import pandas as pd

    from gaitlab import skeleton
    from gaitlab.errors import InputError, MetricsError
    from gaitlab.gait import compute_gait, read_trajectories
    from gaitlab.gait.api import metrics_from_motion
    from gaitlab.gait.events import event_options_for
    from gaitlab.gait.motion import MOTION_SUFFIXES, read_motion
    from gaitlab.mocap.mapping import read_mapping_file

    correction = hs_correction or _session_hs_correction(source) or "heel_landing"
    options = event_options_for(event_method, hs_correction=correction)
    mapping = read_mapping_file(markers) if markers is not None else None
    time_s = keypoints = None
    try:
        if source.suffix.lower() in MOTION_SUFFIXES:
            motion = read_motion(source, mapping=mapping, bvh_scale_m=bvh_scale, bvh_up_axis=bvh_up)
            time_s, keypoints = motion.time_s, motion.keypoints_m
            result = metrics_from_motion(
                motion, event_options=options, min_cycles=min_cycles, events=events
            )
        else:
            table = read_trajectories(source)
            odom = None
            if odometry is not None:
                try:
                    odom = pd.read_csv(odometry)
                except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
                    raise InputError(f"cannot read odometry {odometry}: {err}") from err
            result = compute_gait(
                table,
                odometry=odom,
                event_options=options,
                min_cycles=min_cycles,
                source=str(source),
            )
            if keep_keypoints:
                time_s, keypoints, _ = skeleton.table_to_keypoints(table, source=str(source))
    except MetricsError as err:
        _write_partial(err, out_dir)
        raise
    return result, time_s, keypoints


def _write_exports(
    result: Any, time_s: Any, keypoints: Any, /, *, export_c3d: Path | None,
    export_trc: Path | None, overwrite: bool,
) -> None:
    """``--export-c3d`` (with the cycles' events) and ``--export-trc`` (on even times)."""
    if export_c3d is not None:
        from gaitlab.mocap.c3d import write_c3d

        labelled = result.summary.get("events_source") == "file"
        write_c3d(
            export_c3d, time_s, keypoints, result.events, overwrite=overwrite,
            events_description="the file's own labels" if labelled else "detected by gaitlab",
        )
    if export_trc is not None:
        from gaitlab.mocap.trc import write_trc

        # Camera stamps jitter and frames drop: onto even times, as analyze --export-trc does.
        write_trc(export_trc, time_s, keypoints, resample=True, overwrite=overwrite)


def _echo_summary(s: dict[str, Any], out_dir: Path, /) -> None:
    """The command's result lines: key numbers, the frame, the events' source, the labels."""
    from gaitlab.cli._lines import key_numbers

    typer.echo(
        f"{key_numbers(s)}, progression {s['frame']['progression']}, "
        f"vertical {s['frame']['vertical']} → {out_dir}"
    )
    _echo_events(s)
    cmp = s.get("labelled_comparison")
    if cmp:
        for kind, label in (("heel_strike", "heel strikes"), ("toe_off", "toe offs")):
            e = cmp[kind]
            typer.echo(
                f"vs the file's labels: {label} median {e['median_abs_ms']:.1f} ms, max "
                f"{e['max_abs_ms']:.1f} ms, missed {e['missed']}, extra {e['extra']}"
            )
        typer.echo(f"vs the file's labels: cadence {cmp['cadence_error_pct']:+.2f} %")


def _metrics_of_trials(
    sources: list[Path],
    *,
    out: Path | None,
    markers: Path | None,
    show_markers: bool,
    event_method: str,
    hs_correction: str | None,
    events: str,
    min_cycles: int,
    overwrite: bool,
    single: dict[str, Any],
) -> None:
    """``gaitlab metrics A.c3d B.c3d … --out DIR``: one visit's trials, one summary."""
    from gaitlab.cli._lines import key_numbers
    from gaitlab.errors import MetricsError
    from gaitlab.gait.events import event_options_for
    from gaitlab.gait.motion import describe, read_motion
    from gaitlab.gait.trials import metrics_from_trials
    from gaitlab.io.atomic import check_output_path
    from gaitlab.mocap.mapping import read_mapping_file

    mapping = read_mapping_file(markers) if markers is not None else None
    if show_markers:
        _check_trials(sources, out=Path("-"), options=single)
        for path in sources:
            typer.echo(f"{path}:")
            for line in describe(read_motion(path, mapping=mapping)):
                typer.echo(f"  {line}")
        return
    _check_trials(sources, out=out, options=single)
    assert out is not None  # _check_trials refused it
    inputs = [*sources, *([markers] if markers is not None else [])]
    check_output_path(out, overwrite=overwrite, what="metrics folder", folder=True, inputs=inputs)
    options = event_options_for(event_method, hs_correction=hs_correction or "heel_landing")
    try:
        result = metrics_from_trials(
            sources, mapping=mapping, event_options=options, min_cycles=min_cycles, events=events
        )
    except MetricsError as err:
        _write_partial(err, out)
        raise
    _write_folder(result, out)
    s = result.summary
    typer.echo(
        f"{len(sources)} trials: {key_numbers(s)}, progression {s['frame']['progression']} → {out}"
    )
    _echo_events(s)
