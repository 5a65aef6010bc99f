"""A dependency-free progress bar for long work (tables, studies): count, rate and time
left on stderr, redrawn at most a few times per second; silent when ``enabled`` is
False or stderr is not a terminal and ``force`` is not set."""
from __future__ import annotations

import sys
import time


class Progress:
    """Use as a context manager; call :meth:`update` with the number of items done.

    Parameters
    ----------
    total : int
        Number of items.
    label : str
        Shown before the bar.
    enabled : bool
        Turn the bar off entirely.
    force : bool
        Draw even when stderr is not a terminal (one line per redraw).
    """

    def __init__(self, total: int, label: str = "", enabled: bool = True, force: bool = False,
                 stream=None, min_interval: float = 0.25):
        self.total = max(int(total), 0)
        self.label = label
        self.stream = stream or sys.stderr
        tty = getattr(self.stream, "isatty", lambda: False)()
        self.enabled = enabled and (tty or force)
        self._tty = tty
        self.done = 0
        self.start = time.perf_counter()
        self._last = 0.0
        self.min_interval = min_interval

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1) -> None:
        self.done += n
        now = time.perf_counter()
        if self.enabled and (now - self._last >= self.min_interval or self.done >= self.total):
            self._last = now
            self._draw(now)

    def rate(self) -> float:
        """Items per second so far."""
        elapsed = time.perf_counter() - self.start
        return self.done / elapsed if elapsed > 0 else 0.0

    def _draw(self, now: float) -> None:
        elapsed = now - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("inf")
        frac = self.done / self.total if self.total else 1.0
        width = 30
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        eta = _hms(left) if left != float("inf") else "?"
        text = (f"{self.label} [{bar}] {self.done}/{self.total} "
                f"{rate:,.1f}/s elapsed {_hms(elapsed)} left {eta}")
        end = "\r" if self._tty else "\n"
        self.stream.write(text + end)
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()


def _hms(seconds: float) -> str:
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h:d}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"
