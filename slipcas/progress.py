"""Progress bars for long work (tables, studies), drawn by tqdm on stderr.

Silent unless stderr is a terminal, or ``force`` is set (for logs: then one plain line
per redraw, no carriage returns). :class:`Progress` is the small interface the callers
use; tqdm does the counting, rate, time left and redraw throttling.
"""
from __future__ import annotations

import io
import os
import sys
import time
from typing import IO

from tqdm import tqdm


class _LineStream:
    """File-like wrapper for a log: each tqdm redraw (``"\\r" + text + padding``) becomes
    one line ``text + "\\n"``."""

    def __init__(self, stream: IO[str]):
        self._stream = stream

    def write(self, s: str) -> None:
        text = s.replace("\r", "").rstrip()
        if text:
            self._stream.write(text + "\n")

    def flush(self) -> None:
        self._stream.flush()


def _columns(stream) -> int:
    """Columns the terminal of ``stream`` reports (0 when it reports none or is no terminal)."""
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return 0


class Progress:
    """A progress bar; use as a context manager and call :meth:`update` with items done.

    Parameters
    ----------
    total : int
        Number of items.
    label : str
        Shown before the bar.
    enabled : bool
        Turn the bar off entirely.
    force : bool
        Draw even when the stream is not a terminal (one line per redraw, for logs).
    stream : file-like, optional
        Where to draw; default ``sys.stderr``.
    min_interval : float
        Least time between redraws, s.
    """

    def __init__(self, total: int, label: str = "", enabled: bool = True, force: bool = False,
                 stream: IO[str] | None = None, min_interval: float = 0.25):
        self.total = max(int(total), 0)
        self.label = label
        self.stream = stream or sys.stderr
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = bool(enabled and (tty or force))
        self.done = 0
        self.start = time.perf_counter()
        sized = tty and _columns(self.stream) > 0  # a terminal of 0 columns (script, CI) drew nothing
        self._bar = tqdm(total=self.total, desc=label or None, file=self.stream if tty else _LineStream(self.stream),
                         disable=not self.enabled, mininterval=min_interval,
                         maxinterval=max(10.0, min_interval), dynamic_ncols=sized, ncols=None if sized else 100,
                         unit="it", leave=True)

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1) -> None:
        """Count ``n`` more items done (redraws at most every ``min_interval`` s)."""
        self.done += n
        self._bar.update(n)

    def rate(self) -> float:
        """Items per second so far."""
        elapsed = time.perf_counter() - self.start
        return self.done / elapsed if elapsed > 0 else 0.0

    def close(self) -> None:
        """Draw the final state and end the bar's line (idempotent)."""
        self._bar.close()
