"""Progress bars for long work (tables, studies), drawn by tqdm on stderr.

Silent unless stderr is a terminal, or ``force`` is set (for logs: then one plain line
per redraw, no carriage returns). :class:`Progress` is the small interface the callers
use; tqdm does the counting, rate, time left and redraw throttling. :class:`Stages` is a
bar over the named stages of one piece of work (read, segment, fit, ...).

Every ``progress=`` argument of the package takes ``True`` (a bar on a terminal),
``False`` (none) or ``"force"`` (a bar also when stderr is piped, one line per redraw);
:func:`mode` reads it, and ``Progress(n, enabled=progress)`` understands all three.
"""
from __future__ import annotations

import io
import os
import sys
import time
from typing import IO, Sequence, Union

from tqdm import tqdm

#: What a ``progress=`` argument takes: True (on a terminal), False (never), "force" (also piped).
ProgressMode = Union[bool, str]


def mode(progress: ProgressMode) -> tuple[bool, bool]:
    """``(enabled, force)`` of a ``progress=`` value (True, False or ``"force"``)."""
    if isinstance(progress, str):
        if progress != "force":
            raise ValueError(f"progress must be True, False or 'force', got {progress!r}")
        return True, True
    return bool(progress), False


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
    enabled : bool or "force"
        Turn the bar off entirely (False); ``"force"`` is ``force=True``.
    force : bool
        Draw even when the stream is not a terminal (one line per redraw, for logs).
    stream : file-like, optional
        Where to draw; default ``sys.stderr``.
    min_interval : float
        Least time between redraws, s.
    """

    def __init__(self, total: int, label: str = "", enabled: ProgressMode = True, force: bool = False,
                 stream: IO[str] | None = None, min_interval: float = 0.25):
        enabled, forced = mode(enabled)
        force = force or forced
        self.total = max(int(total), 0)
        self.label = label
        self.stream = stream or sys.stderr
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = bool(enabled and (tty or force))
        self.done = 0
        self.start = time.perf_counter()
        # a terminal of 0 x 0 (script, CI): tqdm reads -1 rows for sys.stderr and draws nothing,
        # so such a terminal gets a fixed size
        sized = tty and _columns(self.stream) > 0
        self._bar = tqdm(total=self.total, desc=label or None, file=self.stream if tty else _LineStream(self.stream),
                         disable=not self.enabled, mininterval=min_interval,
                         maxinterval=max(10.0, min_interval), dynamic_ncols=sized, ncols=None if sized else 100,
                         nrows=None if sized else 20, unit="it", leave=True)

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


class Stages(Progress):
    """A bar over the named stages of one piece of work: ``with Stages(["read", "fit"],
    "identify", enabled=progress) as st: st.stage("read"); ...; st.stage("fit"); ...``.

    :meth:`stage` counts the stage before it done and shows the new one's name; leaving the
    ``with`` block counts the last one. Redraws at every stage (stages are few and slow).

    Parameters
    ----------
    stages : sequence of str
        Stage names, in order (a stage may be started more than once: e.g. one per file).
    label : str
        Shown before the stage name.
    enabled, force, stream
        As :class:`Progress`.
    """

    def __init__(self, stages: Sequence[str], label: str = "", enabled: ProgressMode = True,
                 force: bool = False, stream: IO[str] | None = None):
        super().__init__(len(stages), label=label, enabled=enabled, force=force, stream=stream,
                         min_interval=0.0)
        self._running = False

    def stage(self, stage: str) -> None:
        """Count the running stage done (if any) and show ``stage`` as the one running."""
        if self._running:
            self.update(1)
        self._running = True
        self._bar.set_description_str(f"{self.label}: {stage}" if self.label else stage)

    def close(self) -> None:
        """Count the running stage done and end the bar's line (idempotent)."""
        if self._running:
            self._running = False
            self.update(min(1, self.total - self.done))
        super().close()
