"""``gaitlab batch`` and ``gaitlab history``: many sessions, and one patient over time."""

# No postponed annotations: analysis_options reads this command's typer parameters at import.
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from gaitlab.cli._analysis import analysis_options
from gaitlab.cli._app import app, language_option

if TYPE_CHECKING:
    from gaitlab.analyze import AnalyzeConfig


@app.command()
@analysis_options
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
    *,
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
    config: "AnalyzeConfig",
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Analyse every session of INPUT into OUT, in parallel and resumably.

    Sessions whose outputs are complete and whose input, configuration, models and metadata are
    unchanged are skipped. OUT gets a folder per session, index.html, sessions.csv, batch.json
    and the patient-history database. Exit code 0 when no session failed, 1 when some did, 2
    for a problem of the whole batch.
    """
    from gaitlab.batch.run import run_batch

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
    language: Annotated[str | None, language_option("the page")] = None,
) -> None:
    """Render PATIENT's gait history (trends with their variability) from a batch's output."""
    from gaitlab.batch.history_report import write_history_report

    path = write_history_report(db, patient, out, rebuild=rebuild, language=language)
    typer.echo(f"wrote {path}", err=True)
