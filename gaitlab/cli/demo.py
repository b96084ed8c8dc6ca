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
    conf_threshold: Annotated[float | None, typer.Option(help="Keypoints below this 2D confidence become gaps (default: the model's recommendation, else 0.01).")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace an earlier demo in OUT.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")] = False,
) -> None:
    """Simulate the demo session, analyse it (trajectories → metrics → report), compare with truth."""
    from gaitlab.analyze import AnalyzeConfig
    from gaitlab.demo import demo_lines, run_demo

    config = AnalyzeConfig(
        model_dir=str(model_dir) if model_dir else None, conf_threshold=conf_threshold
    )
    result = run_demo(
        out, duration_s=duration, seed=seed, overwrite=overwrite, progress=not quiet,
        config=config,
    )
    for line in demo_lines(result):
        typer.echo(line)
