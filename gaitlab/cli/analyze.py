"""``gaitlab analyze``: a recorded session in, the session folder (trajectories → report) out."""

# No postponed annotations: analysis_options reads this command's typer parameters at import.
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from gaitlab import layout
from gaitlab.cli._analysis import analysis_options
from gaitlab.cli._app import app

if TYPE_CHECKING:
    from gaitlab.analyze import AnalyzeConfig


def _existing_session(path: Path) -> Path:
    """Answer a missing input at once, before the analysis (its models and libraries) loads."""
    from gaitlab.errors import InputError

    if not path.exists():
        raise InputError(f"session {path} does not exist")
    return path


def _session_date(value: str | None) -> str | None:
    """An ISO date (YYYY-MM-DD), checked as a batch manifest's is, before the analysis loads."""
    from gaitlab.metadata import parse_session_date

    return parse_session_date(value, where="--session-date")


def _patient_id(value: str | None) -> str | None:
    from gaitlab.metadata import clean_patient_id

    return clean_patient_id(value, where="--patient-id")


def _echo_results(folder: Path) -> None:
    """The key numbers and where the report is (what a user looks at first)."""
    import json

    from gaitlab.cli._lines import key_numbers

    summary = folder / layout.SUMMARY
    if summary.is_file():
        typer.echo(key_numbers(json.loads(summary.read_text("utf-8"))))
    reports = [folder / name for name in (layout.REPORT_HTML, layout.REPORT_PDF)
               if (folder / name).is_file()]
    if reports:
        typer.echo("report: " + ", ".join(str(p) for p in reports))


@app.command()
@analysis_options
def analyze(
    session: Annotated[Path, typer.Argument(help="ROS1 .bag, ROS2 bag folder or Smart Walker Database trial folder.", callback=_existing_session)],
    *,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Session folder to write (default: SESSION.gaitlab beside the input).")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing session folder.")] = False,
    config: "AnalyzeConfig",
    patient_id: Annotated[str | None, typer.Option(help="Patient identifier or pseudonym for the report.", callback=_patient_id)] = None,
    session_date: Annotated[str | None, typer.Option(help="Session date (YYYY-MM-DD) for the report.", callback=_session_date)] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Analyse a recorded walker session: 3D trajectories, gait metrics and the report."""
    from gaitlab.analyze import analyze_session

    metadata = {"patient_id": patient_id, "session_date": session_date}
    result = analyze_session(
        session, out, config=config, overwrite=overwrite, progress=not quiet, metadata=metadata
    )
    run = result.run
    typer.echo(
        f"{result.out_dir}: {run['frame_sets']['analysed']} frame sets, "
        f"{run['throughput_frame_sets_s']:.1f} frame sets/s"
    )
    _echo_results(result.out_dir)
    if result.warnings:  # each was logged as it arose
        typer.echo(f"{len(result.warnings)} warning(s), listed in {result.out_dir / 'run.json'}")
