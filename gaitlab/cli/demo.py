"""``gaitlab demo``: the whole chain on the embedded simulated session."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gaitlab.cli._app import app


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for everything the demo writes.")] = Path("demo-output"),
    duration: Annotated[float | None, typer.Option(help="Length of the simulated session, s (default 20).")] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of the simulated session (default 0).")] = None,
    model_dir: Annotated[Path | None, typer.Option(help="Pose models to use (default: the shipped ones).")] = None,
    conf_threshold: Annotated[float | None, typer.Option(help="One 2D confidence threshold for every keypoint: below it a keypoint is a gap (default: the model's, per keypoint where its contract has them).")] = None,
    overwrite: Annotated[bool, typer.Option(help="Also replace session.* files in OUT that the demo did not write, and simulate afresh (a rerun replaces the demo's own outputs anyway).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")] = False,
) -> None:
    """Simulate the demo session, analyse it (trajectories → metrics → report), compare with truth.

    A rerun in the same OUT replaces the demo's earlier outputs there (reusing the simulated
    session when the scenario is unchanged); files it did not write are never replaced without
    --overwrite.
    """
    from gaitlab.analyze import config_from_options
    from gaitlab.demo import demo_lines, run_demo

    config = config_from_options(model_dir=model_dir, conf_threshold=conf_threshold)
    result = run_demo(
        out, duration_s=duration, seed=seed, overwrite=overwrite, progress=not quiet,
        config=config,
    )
    for line in demo_lines(result):
        typer.echo(line)
