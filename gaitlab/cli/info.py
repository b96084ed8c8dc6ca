"""``gaitlab version``: what is installed."""

from __future__ import annotations

import typer

from gaitlab.cli._app import app


@app.command()
def version() -> None:
    """Print gaitlab's version."""
    from gaitlab import __version__

    typer.echo(f"gaitlab {__version__}")
