"""The typer application that every command module registers on.

Two things make every command behave as the README promises, whichever way it is run (the
``gaitlab`` script, ``python cli.py`` or typer's ``CliRunner``):

* help is click's plain formatter, wrapped to the terminal (at most 80 columns): typer's rich
  panels cut long option names to ``--strict-metad…`` on an 80-column terminal;
* a usage error (a missing or unknown option, a bad value) is one line ``error: …`` naming the
  option, exit code 2, and a :class:`~gaitlab.errors.GaitlabError` raised by a command is the
  same one line, exit code 2.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO, Any

import typer
from typer.core import TyperGroup

from gaitlab.errors import GaitlabError

__all__ = ["OneLineError", "app", "command_group", "language_option"]

# Click's usage-error class, whichever click typer runs on (typer ≥ 0.26 carries its own copy,
# whose classes are not the click package's): the base of typer's public BadParameter.
_UsageError: type[Exception] = next(
    c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError"
)


class OneLineError(typer.BadParameter):
    """A usage or input error shown as ``error: …`` on one line of stderr (exit code 2)."""

    exit_code = 2

    def format_message(self) -> str:
        """The message alone (click would prefix ``Invalid value:``)."""
        return str(self.message)

    def show(self, file: IO[Any] | None = None) -> None:
        """Print the one line (no usage text, no box)."""
        typer.echo(f"error: {self.message}", file=file, err=True)


def _click_message(err: Exception) -> str:
    """Click's message on one line, starting lower-case like gaitlab's own messages."""
    text = " ".join(str(getattr(err, "format_message", err.__str__)()).split())
    return text[:1].lower() + text[1:]


@contextmanager
def _one_line_errors() -> Iterator[None]:
    try:
        yield
    except OneLineError:
        raise
    except _UsageError as err:
        if type(err).__name__ == "NoArgsIsHelpError":  # the help, asked for by giving no args
            raise
        raise OneLineError(_click_message(err)) from err
    except GaitlabError as err:
        raise OneLineError(str(err)) from err


class _Group(TyperGroup):
    """A command group whose usage errors, at any depth, are one line."""

    def make_context(
        self,
        info_name: str | None,
        args: list[str],
        parent: Any = None,
        **extra: Any,
    ) -> Any:
        with _one_line_errors():
            return super().make_context(info_name, args, parent, **extra)

    def invoke(self, ctx: Any) -> Any:
        with _one_line_errors():
            return super().invoke(ctx)


def command_group(**options: Any) -> typer.Typer:
    """A :class:`typer.Typer` with gaitlab's help and error conventions (for sub-commands too)."""
    return typer.Typer(
        cls=_Group,
        rich_markup_mode=None,
        add_completion=False,
        pretty_exceptions_enable=False,
        **options,
    )


app = command_group(
    name="gaitlab",
    help="Clinical gait analysis from smart-walker RGB-D recordings.",
    no_args_is_help=True,
)


@app.callback()
def _root() -> None:
    """Clinical gait analysis from smart-walker RGB-D recordings."""


def language_option(what: str, /) -> Any:
    """The ``--language`` option of a command that writes for a reader (``what``: "the report").

    One spelling, metavar and default for every command (the languages are
    :data:`gaitlab.report.i18n.LANGUAGES`, not imported here to keep ``--help`` fast).
    """
    return typer.Option(
        "--language", metavar="<pt|es|en>",
        help=f"Language of {what} (default: the environment's locale, else English).",
    )
