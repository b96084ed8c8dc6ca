"""Command-line interface: thin commands over the library, one module per command group.

Each command parses its options and calls one library function; the application
(:mod:`gaitlab.cli._app`) turns a usage error or a :class:`~gaitlab.errors.GaitlabError` into a
one-line ``error: …`` on stderr and exit code 2, however it is run. Heavy imports happen inside
the commands so ``gaitlab --help`` stays fast.
"""

from __future__ import annotations

import logging
import sys

from gaitlab.cli import agreement as _agreement  # noqa: F401
from gaitlab.cli import analyze as _analyze  # noqa: F401
from gaitlab.cli import batch as _batch  # noqa: F401
from gaitlab.cli import calibrate as _calibrate  # noqa: F401
from gaitlab.cli import demo as _demo  # noqa: F401
from gaitlab.cli import info as _info  # noqa: F401  (registers its commands)
from gaitlab.cli import inspect as _inspect  # noqa: F401
from gaitlab.cli import metrics as _metrics  # noqa: F401
from gaitlab.cli import overlay as _overlay  # noqa: F401
from gaitlab.cli import report as _report  # noqa: F401
from gaitlab.cli import simulate as _simulate  # noqa: F401
from gaitlab.cli import train as _train  # noqa: F401
from gaitlab.cli._app import app
from gaitlab.errors import GaitlabError

__all__ = ["app", "main"]


INTERRUPTED = 130
"""Exit code of a run stopped by Ctrl-C (128 + SIGINT, as a shell reports it)."""
INTERRUPTED_MESSAGE = "interrupted: finished outputs are kept, nothing half-written is left"


def main(argv: list[str] | None = None) -> int:
    """Run the gaitlab CLI; return its exit code (0 ok, 1 a failed result, 2 a user error)."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s: %(message)s")
    try:
        app(args=argv, prog_name="gaitlab")
    except GaitlabError as err:  # raised outside a command (the app reports those itself)
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"error: {INTERRUPTED_MESSAGE}", file=sys.stderr)
        return INTERRUPTED
    except SystemExit as err:  # typer ends every run with SystemExit (130 for Ctrl-C)
        if err.code == INTERRUPTED:
            print(f"error: {INTERRUPTED_MESSAGE}", file=sys.stderr)
        if err.code is None or isinstance(err.code, int):
            return err.code or 0
        print(f"error: {err.code}", file=sys.stderr)
        return 1
    return 0
