"""``gaitlab overlay``: the overlay video of an analysed session, from its folder and its bag."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gaitlab.cli._app import app, language_option


@app.command()
def overlay(
    session_folder: Annotated[Path, typer.Argument(help="Session folder written by `gaitlab analyze`.")],
    recording: Annotated[Path | None, typer.Option("--recording", help="The bag it was analysed from (default: run.json's session path, or that name beside the folder).")] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Video file to write (default: SESSION_FOLDER/overlay.mp4).")] = None,
    rate: Annotated[float | None, typer.Option("--rate", help="Reduced frame rate, Hz (every k-th frame set; default: the recording's rate).")] = None,
    crf: Annotated[int, typer.Option("--crf", min=0, max=51, help="H.264 quality: lower is better and bigger (default 28).")] = 28,
    truth: Annotated[bool | None, typer.Option("--truth/--no-truth", help="Draw the simulator's true skeleton (default: when the bag has a .truth folder beside it).")] = None,
    language: Annotated[str | None, language_option("the labels")] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace an existing video.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Write overlay.mp4: the session with its detected skeleton, gait events and cycles."""
    from gaitlab.analyze.video import write_overlay_video

    result = write_overlay_video(
        session_folder, recording=recording, out=out, rate_hz=rate, crf=crf, truth=truth,
        language=language, overwrite=overwrite, progress=not quiet,
    )
    typer.echo(
        f"wrote {result.path}: {result.n_frames} frames at {result.rate_hz:.2f} Hz, "
        f"{result.size_bytes / 1e6:.1f} MB ({result.bitrate_mbit_s:.2f} Mbit/s)"
    )
