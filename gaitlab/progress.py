"""A small progress bar on stderr: items done, rate and ETA, redrawn at most a few times a second.

Written here rather than taken from a library because the runtime dependencies carry none
(click is not a dependency of typer's current releases) and the needs are tiny. It draws only
on a terminal unless ``force`` is set, so logs and CI output stay clean.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import TextIO

REPORT_INTERVAL_S = 0.5
"""Least time between two calls of a :class:`Progress`'s ``on_update``, s."""


def _clock(seconds: float) -> str:
    seconds = max(0, round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h:d}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    """Progress of a long loop, shown on stderr.

    Parameters
    ----------
    total : int or None
        Number of items expected (None: unknown, no ETA).
    label : str
        What is being done, e.g. ``"analyzing"``.
    unit : str
        Name of one item, e.g. ``"frame sets"``.
    enabled : bool
        Draw anything at all.
    force : bool
        Draw even when stderr is not a terminal.
    on_update : callable, optional
        Called as ``on_update(done, total)`` at most every :data:`REPORT_INTERVAL_S` and once
        more on :meth:`close`, whether or not anything is drawn: how a worker process tells
        the batch's parent how far it is.

    Notes
    -----
    Safe to use from several threads (a Dask client's event loop updates the batch's bar
    while the main thread counts finished sessions).
    """

    def __init__(
        self,
        total: int | None,
        /,
        *,
        label: str,
        unit: str = "items",
        enabled: bool = True,
        force: bool = False,
        stream: TextIO | None = None,
        on_update: Callable[[int, int | None], None] | None = None,
    ) -> None:
        self.total = total
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        self.enabled = enabled and (force or self.stream.isatty())
        self.done = 0
        self.note = ""
        self._noted = False
        self.on_update = on_update
        self._start = time.perf_counter()
        self._last_draw = 0.0
        self._last_report = 0.0
        self._lock = threading.Lock()

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def rate(self) -> float:
        """Items per second so far."""
        elapsed = time.perf_counter() - self._start
        return self.done / elapsed if elapsed > 0 else 0.0

    def update(self, n: int = 1, /) -> None:
        """Count ``n`` more items done."""
        with self._lock:
            self.done += n
            now = time.perf_counter()
            if self.on_update is not None and now - self._last_report >= REPORT_INTERVAL_S:
                self._last_report = now
                self.on_update(self.done, self.total)
            self._redraw(now)

    def set_note(self, note: str, /) -> None:
        """Show ``note`` after the counts (what each running part is doing)."""
        with self._lock:
            self.note = note
            self._redraw(time.perf_counter())

    def print(self, line: str, /) -> None:
        """Write ``line`` above the bar (an event worth a line of its own: a failure)."""
        with self._lock:
            if not self.enabled:
                return
            self.stream.write(f"\r\x1b[K{line}\n")
            self._draw(final=False)

    def _redraw(self, now: float) -> None:
        if self.enabled and now - self._last_draw >= 0.25:
            self._last_draw = now
            self._draw(final=False)

    def _draw(self, *, final: bool) -> None:
        rate = self.rate
        # a slow count (sessions) reads better per minute than as 0.0/s
        rate_text = f"{rate:.1f}/s" if rate >= 1 or rate == 0 else f"{60 * rate:.1f}/min"
        if self.total:
            frac = min(1.0, self.done / self.total)
            bar = "#" * int(frac * 24)
            eta = (self.total - self.done) / rate if rate > 0 else float("nan")
            eta_text = _clock(eta) if eta == eta else "--:--"
            text = (
                f"\r{self.label} [{bar:<24}] {self.done}/{self.total} {self.unit} "
                f"{rate_text} ETA {eta_text}"
            )
        else:
            text = f"\r{self.label} {self.done} {self.unit} {rate_text}"
        if self.note and not final:
            text += f" | {self.note}"
            self._noted = True
        if self._noted:  # a note's length changes: \x1b[K clears what a longer line left
            text += "\x1b[K"
        self.stream.write(text + ("\n" if final else ""))
        self.stream.flush()

    def close(self) -> None:
        """Draw the final state and end the line; report it to ``on_update`` too."""
        with self._lock:
            if self.on_update is not None:
                self.on_update(self.done, self.total)
                self.on_update = None
            if self.enabled:
                self._draw(final=True)
                self.enabled = False
