"""Reading vertical-hop CSV logs.

Format: optional ``#`` comment lines, one header line, then numeric rows.  The
delimiter is a comma (a semicolon or tab is accepted if the header uses it).
Columns are found by name, case-insensitive:

- time: ``time``, ``t`` or ``timestamp``, unit ``[s]``, ``[ms]`` or ``[us]`` (SI ``s``
  when absent);
- height: ``z`` or ``height``, unit ``[m]`` or ``[mm]`` (``m`` when absent).

Units may also be written in parentheses, ``time (ms)``.  Comment lines of the form
``# key: value`` are returned as metadata.  Every problem raises :class:`HopLogError`
naming the file, the (1-based) line number and the reason.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

import numpy as np

from slipcas.errors import SlipcasError

__all__ = ["HopLog", "HopLogError", "read_hop_log", "TIME_UNITS", "HEIGHT_UNITS"]

PathLike = Union[str, Path]

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}
HEIGHT_UNITS = {"m": 1.0, "mm": 1e-3}
TIME_ALIASES = ("time", "t", "timestamp")
HEIGHT_ALIASES = ("z", "height")

#: Heights above this in a metre column are taken as millimetres written as metres.
MAX_PLAUSIBLE_HEIGHT_M = 5.0


class HopLogError(SlipcasError, ValueError):
    """A hop log that cannot be used.

    Attributes
    ----------
    path : str
        The file.
    row : int or None
        1-based line number in the file (None when the problem is the whole file).
    reason : str
        What is wrong and, where possible, what to do.
    """

    def __init__(self, path: PathLike, row: int | None, reason: str):
        self.path = str(path)
        self.row = row
        self.reason = reason
        where = f"{self.path}: row {row}" if row is not None else self.path
        super().__init__(f"{where}: {reason}")


@dataclass
class HopLog:
    """A vertical-hop log in SI units.

    Attributes
    ----------
    path : str
        Source file.
    t : numpy.ndarray
        Sample times, s, strictly increasing.
    z : numpy.ndarray
        Measured heights, m.
    rows : numpy.ndarray
        1-based line number in the file of each sample (for error messages).
    meta : dict
        ``# key: value`` comment metadata.
    """

    path: str
    t: np.ndarray
    z: np.ndarray
    rows: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def sample_rate(self) -> float:
        """Median sample rate, Hz."""
        return float(1.0 / np.median(np.diff(self.t)))


_UNIT_RE = re.compile(r"^\s*([^\[\(]*?)\s*(?:[\[\(]\s*([^\]\)]*?)\s*[\]\)])?\s*$")


def _split_header(name: str) -> tuple[str, str | None]:
    mt = _UNIT_RE.match(name)
    if not mt:
        return name.strip().lower(), None
    base, unit = mt.group(1).strip().lower(), mt.group(2)
    return base, (unit.strip() if unit is not None else None)


def _find_column(
    path: PathLike, row: int, headers: list[tuple[str, str | None]], raw: list[str],
    override: str | None, aliases: tuple[str, ...], what: str,
) -> int:
    if override is not None:
        want = override.strip().lower()
        for i, (base, _) in enumerate(headers):
            if base == want or raw[i].strip().lower() == want:
                return i
        raise HopLogError(path, row, f"missing {what} column {override!r}; header has {raw}")
    for alias in aliases:
        for i, (base, _) in enumerate(headers):
            if base == alias:
                return i
    raise HopLogError(
        path, row,
        f"missing {what} column: expected one of {list(aliases)} (optionally with a unit "
        f"such as '{aliases[0]} [..]'), header has {raw}",
    )


def read_hop_log(
    path: PathLike,
    time_column: str | None = None,
    height_column: str | None = None,
) -> HopLog:
    """Read a vertical-hop CSV log.

    Parameters
    ----------
    path : str or pathlib.Path
        CSV file.
    time_column, height_column : str, optional
        Column names overriding the aliases (``time``/``t``/``timestamp`` and
        ``z``/``height``); units are still read from the header.

    Returns
    -------
    HopLog
        Times in s and heights in m.

    Raises
    ------
    HopLogError
        File missing or empty, missing columns, unknown units, non-numeric, NaN or Inf
        values, time not strictly increasing, heights that look like millimetres in a
        metre column.  The message names file, row and reason.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise HopLogError(path, None, f"cannot read file: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise HopLogError(path, None, "not a text CSV file (cannot decode as UTF-8)") from None

    meta: dict[str, str] = {}
    header: list[str] | None = None
    header_row = 0
    delim = ","
    data_lines: list[tuple[int, str]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            body = s[1:].strip()
            if ":" in body:
                key, val = body.split(":", 1)
                meta[key.strip()] = val.strip()
            continue
        if header is None:
            delim = next((c for c in (",", ";", "\t") if c in s), ",")
            header = [h for h in s.split(delim)]
            header_row = lineno
            continue
        data_lines.append((lineno, s))
    if header is None:
        raise HopLogError(path, None, "empty log: no header line")

    parsed = [_split_header(h) for h in header]
    it = _find_column(path, header_row, parsed, header, time_column, TIME_ALIASES, "time")
    iz = _find_column(path, header_row, parsed, header, height_column, HEIGHT_ALIASES, "height")
    t_unit = parsed[it][1] or "s"
    z_unit = parsed[iz][1] or "m"
    if t_unit.lower() not in TIME_UNITS:
        raise HopLogError(path, header_row, f"unknown time unit [{t_unit}]; use [s], [ms] or [us]")
    if z_unit.lower() not in HEIGHT_UNITS:
        raise HopLogError(path, header_row, f"unknown height unit [{z_unit}]; use [m] or [mm]")
    if not data_lines:
        raise HopLogError(path, header_row + 1, "no data rows after the header")

    n = len(data_lines)
    rows = np.fromiter((ln for ln, _ in data_lines), dtype=int, count=n)
    try:  # fast path (C parser); the slow loop below only runs to locate a problem
        arr = np.loadtxt([s for _, s in data_lines], delimiter=delim, usecols=(it, iz),
                         ndmin=2, dtype=float)
        t, z = arr[:, 0].copy(), arr[:, 1].copy()
    except ValueError:
        t, z = _slow_parse(path, data_lines, delim, it, iz)
    for vals, name in ((t, "time"), (z, "height")):
        nonfinite = np.flatnonzero(~np.isfinite(vals))
        if nonfinite.size:
            j = int(nonfinite[0])
            raise HopLogError(path, int(rows[j]), f"{name} value is {vals[j]} (NaN/Inf not allowed)")

    t *= TIME_UNITS[t_unit.lower()]
    z *= HEIGHT_UNITS[z_unit.lower()]
    if n < 2:
        raise HopLogError(path, int(rows[0]), "only one sample")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        j = int(bad[0]) + 1
        raise HopLogError(
            path, int(rows[j]),
            f"time not increasing: {t[j]:.6g} s after {t[j - 1]:.6g} s (row {rows[j - 1]})",
        )
    if HEIGHT_UNITS[z_unit.lower()] == 1.0:
        big = np.flatnonzero(np.abs(z) > MAX_PLAUSIBLE_HEIGHT_M)
        if big.size:
            j = int(big[0])
            raise HopLogError(
                path, int(rows[j]),
                f"height {z[j]:.6g} m is implausible for a hopping robot (> "
                f"{MAX_PLAUSIBLE_HEIGHT_M:g} m): the values look like millimetres; "
                f"label the column '{parsed[iz][0]} [mm]'",
            )
    return HopLog(path=str(path), t=t, z=z, rows=rows, meta=meta)


def _slow_parse(path, data_lines, delim, it, iz):
    n = len(data_lines)
    t = np.empty(n)
    z = np.empty(n)
    ncol = max(it, iz) + 1
    for j, (lineno, s) in enumerate(data_lines):
        cells = s.split(delim)
        if len(cells) < ncol:
            raise HopLogError(path, lineno, f"expected at least {ncol} columns, found {len(cells)}")
        for col, dest, name in ((it, t, "time"), (iz, z, "height")):
            cell = cells[col].strip()
            try:
                v = float(cell)
            except ValueError:
                raise HopLogError(path, lineno, f"{name} value {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise HopLogError(path, lineno, f"{name} value is {cell} (NaN/Inf not allowed)")
            dest[j] = v
    return t, z
