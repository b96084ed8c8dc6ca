"""``gaitlab batch`` and ``gaitlab history``: many sessions, and one patient over time."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gaitlab.cli._app import app


@app.command()
def batch(
    source: Annotated[
        Path,
        typer.Argument(
            metavar="INPUT",
            help="Folder searched for sessions (ROS1 .bag, ROS2 bag folders, Smart Walker "
            "Database trials), one bag, or a manifest CSV (session, patient_id, session_date, "
            "protocol, notes).",
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Batch output folder.")],
    jobs: Annotated[
        int, typer.Option("--jobs", "-j", min=1, help="Sessions analysed at a time (processes).")
    ] = 1,
    scheduler: Annotated[
        str | None,
        typer.Option(help="Run on a Dask cluster: the scheduler's tcp://HOST:PORT."),
    ] = None,
    strict_metadata: Annotated[
        bool,
        typer.Option(
            "--strict-metadata",
            help="Fail sessions without patient id or date instead of analysing them.",
        ),
    ] = False,
    rehash: Annotated[
        bool,
        typer.Option(
            "--rehash", help="Hash every input instead of trusting the cached checksums."
        ),
    ] = False,
    model_dir: Annotated[
        Path | None,
        typer.Option(help="Folder with pose2d.onnx and lift3d.onnx (default: the shipped models)."),
    ] = None,
    calibration: Annotated[
        list[Path] | None,
        typer.Option(help="Calibration file overriding the bags' (repeatable)."),
    ] = None,
    profile: Annotated[Path | None, typer.Option(help="Topic profile file (TOML or JSON).")] = None,
    depth_only: Annotated[bool, typer.Option(help="Ignore the colour streams.")] = False,
    filter_name: Annotated[
        str, typer.Option("--filter", help="Temporal filter: lowpass, one_euro or none.")
    ] = "lowpass",
    conf_threshold: Annotated[
        float | None,
        typer.Option(
            help="Keypoints below this 2D confidence become gaps "
            "(default: the model's recommendation, else 0.01)."
        ),
    ] = None,
    event_method: Annotated[
        str, typer.Option(help="Gait event method: zeni, velocity or zeni+velocity.")
    ] = "zeni",
    norms: Annotated[
        str | None, typer.Option(help="Normative reference for the reports (file or name).")
    ] = None,
    report: Annotated[bool, typer.Option(help="Write report.html and report.pdf.")] = True,
    pdf: Annotated[bool, typer.Option(help="Write report.pdf as well as report.html.")] = True,
    threads: Annotated[
        int | None,
        typer.Option(help="ONNX Runtime threads per session (default: cores / jobs)."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Analyse every session of INPUT into OUT, in parallel and resumably.

    Sessions whose outputs are complete and whose input, configuration, models and metadata are
    unchanged are skipped. OUT gets a folder per session, index.html, sessions.csv, batch.json
    and the patient-history database. Exit code 0 when no session failed, 1 when some did, 2
    for a problem of the whole batch.
    """
    from gaitlab.analyze import AnalyzeConfig
    from gaitlab.batch.run import run_batch

    formats: tuple[str, ...] = ("html", "pdf") if pdf else ("html",)
    config = AnalyzeConfig(
        model_dir=str(model_dir) if model_dir else None,
        calibration=tuple(str(p) for p in calibration or ()),
        profile=str(profile) if profile else None,
        depth_only=depth_only,
        filter=filter_name,
        conf_threshold=conf_threshold,
        event_method=event_method,
        norms=norms,
        report_formats=formats if report else (),
        threads=threads,
    )
    result = run_batch(
        source,
        out,
        config=config,
        jobs=jobs,
        scheduler=scheduler,
        strict_metadata=strict_metadata,
        rehash=rehash,
        progress=not quiet,
    )
    for line in result.summary_lines():
        typer.echo(line, err=True)
    if not result.ok:
        raise typer.Exit(code=1)


@app.command()
def history(
    patient: Annotated[str, typer.Argument(help="The patient's id, as in the metadata.")],
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Report file to write (.html or .pdf).")
    ],
    db: Annotated[
        Path,
        typer.Option(
            "--db", help="Batch output folder holding gaitlab-history.sqlite (or the file)."
        ),
    ] = Path("."),
    rebuild: Annotated[
        bool,
        typer.Option("--rebuild", help="Rebuild the database from the session folders first."),
    ] = False,
) -> None:
    """Render PATIENT's gait history (trends with their variability) from a batch's output."""
    from gaitlab.batch.history_report import write_history_report

    path = write_history_report(db, patient, out, rebuild=rebuild)
    typer.echo(f"wrote {path}", err=True)
