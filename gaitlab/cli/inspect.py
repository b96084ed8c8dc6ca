"""``gaitlab inspect SESSION``: what a session holds, before a long run."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gaitlab.cli._app import app


@app.command()
def inspect(
    session: Annotated[
        Path, typer.Argument(help="ROS1 .bag, ROS2 bag folder or Smart Walker Database trial.")
    ],
    profile: Annotated[
        Path | None, typer.Option("--profile", help="Topic profile (TOML or JSON).")
    ] = None,
    calibration: Annotated[
        list[Path] | None,
        typer.Option("--calibration", help="Calibration file(s) overriding the bag's."),
    ] = None,
    single_camera: Annotated[
        bool, typer.Option("--single-camera", help="Accept a bag with one camera only.")
    ] = False,
    depth_only: Annotated[
        bool, typer.Option("--depth-only", help="Use the depth streams only.")
    ] = False,
    no_scan: Annotated[
        bool, typer.Option("--no-scan", help="Skip reading header stamps (no rates or gaps).")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of text.")] = False,
) -> None:
    """Show topics, counts, rates, gaps, calibration and the streams analyze would use."""
    from gaitlab.bags.inspect import inspect_session
    from gaitlab.floor import floor_check_entries

    info = inspect_session(
        session,
        profile=profile,
        calibration=list(calibration) if calibration else None,
        single_camera=single_camera,
        depth_only=depth_only,
        scan=not no_scan,
        floor=floor_check_entries,
    )
    typer.echo(info.to_json() if as_json else info.to_text())
    if info.problems:
        raise typer.Exit(code=1)
