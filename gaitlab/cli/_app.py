"""The typer application that every command module registers on."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="gaitlab",
    help="Clinical gait analysis from smart-walker RGB-D recordings.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Clinical gait analysis from smart-walker RGB-D recordings."""
