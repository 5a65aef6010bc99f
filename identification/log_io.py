"""Reading vertical-hop logs: CSV files from real loggers, arrays and data frames.

CSV format: optional ``#`` comment lines, one header line, then numeric rows.  The
delimiter is a comma (a semicolon or tab is accepted if the header uses it); other
columns are ignored.  Columns are found by name, case-insensitive, or given with
``time_column`` / ``height_column``:

- time: ``time``, ``t`` or ``timestamp``; unit ``s``, ``ms`` or ``us``;
- height: ``z`` or ``height``; unit ``m``, ``mm`` or ``counts`` (encoder counts, which
  need ``counts_per_m``).

The unit is written in the header in brackets or parentheses (``time [ms]``,
``z (mm)``) or after an underscore (``time_ms``, ``z_mm``), header cells quoted or not;
or it is given with ``time_unit`` / ``height_unit`` for a header without one (an option
that contradicts the header's unit is an error naming both). Without either, SI (``s``,
``m``) is assumed.  Heights are converted as
``z = value * scale + height_offset`` (m), with ``scale = 1/counts_per_m`` for counts.
Comment lines ``# key: value`` are returned as metadata.

Every problem raises :class:`HopLogError` (a ``ValueError``) naming the file, the
1-based line number (``row``; for arrays: the 1-based ``sample``) and the reason.
Heights that cannot be metres raise its subclass :class:`UnitError`.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Union, overload

import numpy as np

from slipcas.errors import SlipcasError

__all__ = [
    "HopLog",
    "HopLogError",
    "UnitError",
    "read_hop_log",
    "as_hop_log",
    "as_hop_logs",
    "TIME_UNITS",
    "HEIGHT_UNITS",
    "MIN_SAMPLES",
]

PathLike = Union[str, Path]

#: Seconds per unit of the time column.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}
#: Metres per unit of the height column (``counts`` use ``1/counts_per_m``).
HEIGHT_UNITS = {"m": 1.0, "mm": 1e-3, "counts": None}
_COUNT_NAMES = ("counts", "count", "cnt", "ticks")
TIME_ALIASES = ("time", "t", "timestamp")
HEIGHT_ALIASES = ("z", "height")
#: A log needs at least this many samples.
MIN_SAMPLES = 2

#: Heights above this in a metre column are taken as millimetres written as metres.
MAX_PLAUSIBLE_HEIGHT_M = 5.0


#: a log whose first stamp is this late (s) has absolute (epoch) stamps
EPOCH_LIKE = 1e5


def log_origin(t) -> float:
    """The time shown as 0 for a log: its first stamp when the stamps are absolute (epoch
    seconds, a first stamp of 1e5 s or later), else 0 (the log's own times)."""
    t_first = float(np.asarray(t)[0])
    return t_first if abs(t_first) >= EPOCH_LIKE else 0.0


class HopLogError(SlipcasError, ValueError):
    """A hop log that cannot be used.

    Attributes
    ----------
    path : str
        The file (or the name given to arrays).
    row : int or None
        1-based line number in the file, or 1-based sample number for arrays (None when
        the problem is the whole log).
    reason : str
        What is wrong and, where possible, what to do.
    """

    def __init__(self, path: PathLike, row: int | None, reason: str, row_label: str = "row"):
        self.path = str(path)
        self.row = row
        self.reason = reason
        where = f"{self.path}: {row_label} {row}" if row is not None else self.path
        super().__init__(f"{where}: {reason}")


class UnitError(HopLogError):
    """The numbers cannot be in the units assumed (e.g. a millimetre column read as metres)."""


class SampledLog:
    """What every log of samples read from a file or arrays answers (:class:`HopLog`,
    :class:`~slipcas.identification.running.RunLog`): its name, sample rate and errors that
    name the file, the row and the reason. Subclasses have ``path``, ``t``, ``rows`` and
    ``row_label`` fields and set :attr:`error_class`."""

    error_class: ClassVar[type] = HopLogError
    # the fields every subclass has (declared here for type checkers; the dataclass
    # subclasses define them)
    path: str
    t: np.ndarray
    rows: np.ndarray
    row_label: str

    @property
    def name(self) -> str:
        """The file name or the array log's name."""
        return self.path

    @property
    def sample_rate(self) -> float:
        """Median sample rate, Hz."""
        return float(1.0 / np.median(np.diff(self.t)))

    def error(self, index: int | None, reason: str, cls: type | None = None) -> HopLogError:
        """An error (``cls``, default :attr:`error_class`) about sample ``index`` (0-based,
        clipped to the log; None for the whole log)."""
        row = None if index is None else int(self.rows[min(max(index, 0), len(self.rows) - 1)])
        return (cls or self.error_class)(self.path, row, reason, self.row_label)


@dataclass
class HopLog(SampledLog):
    """A vertical-hop log in SI units.

    Attributes
    ----------
    path : str
        Source file, or the name of an array log (``HopLog.from_arrays(..., name=)``).
    t : numpy.ndarray
        Sample times, s, strictly increasing.
    z : numpy.ndarray
        Measured heights, m.
    rows : numpy.ndarray
        1-based line number in the file (arrays: 1-based sample number) of each sample,
        for error messages.
    meta : dict
        ``# key: value`` comment metadata, plus ``time_unit``/``height_unit`` read.
    row_label : str
        ``"row"`` (file lines) or ``"sample"`` (arrays), used in error messages.
    """

    path: str
    t: np.ndarray
    z: np.ndarray
    rows: np.ndarray
    meta: dict = field(default_factory=dict)
    row_label: str = "row"


    @classmethod
    def from_arrays(
        cls,
        t: Any,
        z: Any,
        name: str = "<arrays>",
        *,
        time_unit: str = "s",
        height_unit: str = "m",
        counts_per_m: float | None = None,
        height_offset: float = 0.0,
    ) -> "HopLog":
        """A log from sample times and heights.

        Parameters
        ----------
        t, z : array_like
            Sample times and heights (1-D, same length), in ``time_unit`` and
            ``height_unit``.
        name : str
            Name used in error messages and results.
        time_unit : {"s", "ms", "us"}
        height_unit : {"m", "mm", "counts"}
        counts_per_m : float, optional
            Encoder counts per metre of height (required for ``height_unit="counts"``).
        height_offset : float
            Added to the converted heights, m.

        Raises
        ------
        HopLogError
            Not 1-D numeric arrays of equal length, fewer than :data:`MIN_SAMPLES`
            samples, NaN/Inf, time not strictly increasing, bad units or scale (the
            message names the 1-based sample).
        """
        name = str(name)
        tscale = _time_scale(name, None, time_unit, "time_unit", "sample")
        zscale = _height_scale(name, None, height_unit, counts_per_m, "height_unit", "sample")
        offset = _check_offset(name, height_offset)
        arrs = []
        for what, v in (("t", t), ("z", z)):
            try:
                a = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise HopLogError(name, None, f"{what} must be a 1-D array of numbers, got "
                                  f"{type(v).__name__}", "sample") from None
            if a.ndim != 1:
                raise HopLogError(name, None, f"{what} must be 1-D, got shape {a.shape}", "sample")
            arrs.append(a.copy())
        ta, za = arrs
        if ta.size != za.size:
            raise HopLogError(name, None, f"t and z differ in length ({ta.size} vs {za.size})",
                              "sample")
        rows = np.arange(1, ta.size + 1)
        meta = {"time_unit": time_unit, "height_unit": height_unit}
        return _finish(name, ta, za, rows, tscale, zscale, offset, height_unit, meta, "sample",
                       "z")


# ------------------------------------------------------------------------ units
@overload
def _norm_unit(u: str) -> str: ...
@overload
def _norm_unit(u: None) -> None: ...
def _norm_unit(u: str | None) -> str | None:
    if u is None:
        return None
    u = u.strip().lower()
    if u in _COUNT_NAMES:
        return "counts"
    return u


def _time_scale(path, row, unit, arg, row_label="row") -> float:
    u = _norm_unit(unit)
    if u not in TIME_UNITS:
        src = f"{arg}={unit!r}" if arg else f"[{unit}]"
        raise HopLogError(path, row, f"unknown time unit {src}; use s, ms or us", row_label)
    return TIME_UNITS[u]


def _height_scale(path, row, unit, counts_per_m, arg, row_label="row") -> float:
    u = _norm_unit(unit)
    if u not in HEIGHT_UNITS:
        src = f"{arg}={unit!r}" if arg else f"[{unit}]"
        raise HopLogError(path, row, f"unknown height unit {src}; use m, mm or counts", row_label)
    if u == "counts":
        if counts_per_m is None:
            raise HopLogError(path, row, "height is in encoder counts: give counts_per_m=... "
                              "(CLI --counts-per-m), the counts per metre of height", row_label)
        try:
            c = float(counts_per_m)
        except (TypeError, ValueError):
            c = math.nan
        if not (math.isfinite(c) and c > 0):
            raise HopLogError(path, None, f"counts_per_m must be a positive finite number, got "
                              f"{counts_per_m!r}", row_label)
        return 1.0 / c
    if counts_per_m is not None:
        raise HopLogError(path, None, f"counts_per_m={counts_per_m!r} given but the height unit "
                          f"is {u!r}, not counts (set height_unit='counts')", row_label)
    scale = HEIGHT_UNITS[u]
    assert scale is not None  # (counts are handled above)
    return scale


def _check_offset(path, height_offset) -> float:
    try:
        off = float(height_offset)
    except (TypeError, ValueError):
        off = math.nan
    if not math.isfinite(off):
        raise HopLogError(path, None, f"height_offset must be a finite number (m), got "
                          f"{height_offset!r}")
    return off


def _finish(path, t, z, rows, tscale, zscale, offset, z_unit, meta, row_label, zname) -> HopLog:
    """Validate raw numbers, convert to SI and build the log."""
    n = t.size
    if n < MIN_SAMPLES:
        raise HopLogError(path, int(rows[0]) if n else None,
                          f"only {n} sample(s): a log needs at least {MIN_SAMPLES}", row_label)
    for vals, what in ((t, "time"), (z, "height")):
        nonfinite = np.flatnonzero(~np.isfinite(vals))
        if nonfinite.size:
            j = int(nonfinite[0])
            raise HopLogError(path, int(rows[j]), f"{what} value is {vals[j]} (NaN/Inf not allowed)",
                              row_label)
    t = t * tscale
    z = z * zscale + offset
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        j = int(bad[0]) + 1
        what = "time not increasing (duplicate time)" if dt[j - 1] == 0 else "time not increasing"
        raise HopLogError(
            path, int(rows[j]),
            f"{what}: {t[j]:.9g} s after {t[j - 1]:.9g} s ({row_label} {rows[j - 1]}); "
            f"sample times must be strictly increasing", row_label,
        )
    if z_unit == "m":
        big = np.flatnonzero(np.abs(z - offset) > MAX_PLAUSIBLE_HEIGHT_M)
        if big.size:
            j = int(big[0])
            raise UnitError(
                path, int(rows[j]),
                f"height {z[j]:.6g} m is implausible for a hopping robot (> "
                f"{MAX_PLAUSIBLE_HEIGHT_M:g} m): is the height column in mm? The values look like "
                f"millimetres; label the column '{zname} [mm]' or give height_unit='mm'",
                row_label,
            )
    return HopLog(path=str(path), t=t, z=z, rows=np.asarray(rows), meta=meta, row_label=row_label)


# ------------------------------------------------------------------------ CSV
_UNIT_RE = re.compile(r"^\s*([^\[\(]*?)\s*(?:[\[\(]\s*([^\]\)]*?)\s*[\]\)])?\s*$")


#: Units a header may append to a name with an underscore (``time_ms``, ``z_mm``).
_SUFFIX_UNITS = ("s", "ms", "us", "µs", "m", "mm", *_COUNT_NAMES)


def _split_header(name: str) -> tuple[str, str | None]:
    """``(lower-case base name, unit or None)`` of a header cell: ``time [ms]``,
    ``height (mm)``, ``time_ms``, ``z_mm``, quoted or not."""
    name = name.strip().strip('"\'').strip()
    mt = _UNIT_RE.match(name)
    if not mt:
        return name.strip().lower(), None
    base, unit = mt.group(1).strip().lower(), mt.group(2)
    if unit is None and "_" in base:
        stem, _, suffix = base.rpartition("_")
        if stem and suffix in _SUFFIX_UNITS:
            return stem, suffix
    return base, (unit.strip() if unit is not None else None)


def _unit(path, row, given, header_unit, column, arg) -> str | None:
    """The unit to use: ``given`` (an option) or the header's; an option that contradicts
    the header's unit is a :class:`HopLogError` naming both."""
    if given is None:
        return header_unit
    known = TIME_UNITS if arg == "time_unit" else HEIGHT_UNITS
    if header_unit is not None and _norm_unit(given) in known and _norm_unit(given) != _norm_unit(header_unit):
        raise HopLogError(path, row, f"{arg}={given!r} contradicts the header, whose column "
                          f"{column!r} is in [{header_unit}]; give no unit option or correct the header")
    return given


def _find_column(
    path: PathLike, row: int | None, headers: list[tuple[str, str | None]], raw: list[str],
    override: str | None, aliases: tuple[str, ...], what: str,
) -> int:
    if override is not None:
        want = str(override).strip().lower()
        for i, (base, _) in enumerate(headers):
            if base == want or raw[i].strip().strip('"\'').lower() == want:
                return i
        raise HopLogError(path, row, f"missing {what} column {override!r}; header has {raw}")
    for alias in aliases:
        for i, (base, _) in enumerate(headers):
            if base == alias:
                return i
    raise HopLogError(
        path, row,
        f"missing {what} column: expected one of {list(aliases)} (optionally with a unit "
        f"such as '{aliases[0]} [..]') or give {what}_column=..., header has {raw}",
    )



def read_csv_lines(path: Path, error: type = HopLogError):
    """A logger CSV split into its parts: ``(meta, header, header_row, delim, data_lines,
    ends_with_newline)`` (the last flag tells a truncated last line).

    ``# key: value`` comment lines fill ``meta``; the first other non-blank line is the
    header (delimiter ``,``, ``;`` or tab, whichever it holds); ``data_lines`` are
    ``(line number, text)`` of the rest. Raises ``error`` (naming the file) for an
    unreadable or non-UTF-8 file or one without a header line.
    """
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise error(path, None, f"cannot read file: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise error(path, None, "not a text CSV file (cannot decode as UTF-8)") from None
    meta: dict[str, str] = {}
    header: list[str] | None = None
    header_row, delim = 0, ","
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
            header, header_row = s.split(delim), lineno
            continue
        data_lines.append((lineno, s))
    if header is None:
        raise error(path, None, "empty log: no header line")
    return meta, header, header_row, delim, data_lines, text.endswith("\n")

def read_hop_log(
    path: PathLike,
    time_column: str | None = None,
    height_column: str | None = None,
    time_unit: str | None = None,
    height_unit: str | None = None,
    counts_per_m: float | None = None,
    height_offset: float = 0.0,
    topic: str | None = None,
    field: str | None = None,
    stamp: str | None = None,
) -> HopLog:
    """Read a vertical-hop CSV log (or a ROS bag: ``topic``, ``field``, ``stamp``).

    Parameters
    ----------
    path : str or pathlib.Path
        CSV file.
    time_column, height_column : str, optional
        Column names (with or without their bracket unit) overriding the aliases
        ``time``/``t``/``timestamp`` and ``z``/``height``.
    time_unit : {"s", "ms", "us"}, optional
        Unit of the time column; overrides the header's bracket unit (default: the
        header's, else s).
    height_unit : {"m", "mm", "counts"}, optional
        Unit of the height column; overrides the header's (default: the header's, else m).
    counts_per_m : float, optional
        Encoder counts per metre of height; required when the height is in counts.
    height_offset : float
        Added to every converted height, m (e.g. the height at which the encoder was
        zeroed).
    topic, field, stamp : str, optional
        For a ROS bag (``.bag``, ``.db3``, ``.mcap`` or a ROS 2 bag folder): the height
        topic, the field path in its messages and ``"header"`` or ``"receive"`` stamps;
        see :mod:`slipcas.identification.rosbag_io` (needs ``slipcas[ros]``).

    Returns
    -------
    HopLog
        Times in s, heights in m; ``meta["time_unit"]``/``meta["height_unit"]`` say which
        units were used.

    Raises
    ------
    HopLogError
        File missing, unreadable or empty, no data rows, missing columns, unknown units,
        counts without a valid ``counts_per_m``, non-numeric, NaN or Inf values, a
        truncated last line, duplicate or decreasing times, fewer than
        :data:`MIN_SAMPLES` samples.  The message names file, row and reason.
    UnitError
        Heights that cannot be metres (they look like millimetres).
    """
    from .rosbag_io import is_bag, read_bag_hop_log

    if topic is not None or field is not None or stamp is not None or is_bag(path):
        return _read_bag(read_bag_hop_log, path, topic=topic, field=field, stamp=stamp,
                         time_column=time_column, height_column=height_column, time_unit=time_unit,
                         height_unit=height_unit, counts_per_m=counts_per_m,
                         height_offset=height_offset)
    path = Path(path)
    lean = _read_lean_head(path)
    if lean is not None:  # big logs: numbers parsed from the file, no line held in memory
        meta, header, header_row, delim = lean
        data_lines, complete = None, True
    else:
        meta, header, header_row, delim, data_lines, complete = read_csv_lines(path, HopLogError)

    parsed = [_split_header(h) for h in header]
    it = _find_column(path, header_row, parsed, header, time_column, TIME_ALIASES, "time")
    iz = _find_column(path, header_row, parsed, header, height_column, HEIGHT_ALIASES, "height")
    if parsed[it][1] is None or _norm_unit(parsed[it][1]) in TIME_UNITS:  # a known header unit
        _unit(path, header_row, time_unit, parsed[it][1], header[it].strip(), "time_unit")
    if parsed[iz][1] is None or _norm_unit(parsed[iz][1]) in HEIGHT_UNITS:
        _unit(path, header_row, height_unit, parsed[iz][1], header[iz].strip(), "height_unit")
    t_unit = _norm_unit(time_unit) if time_unit is not None else _norm_unit(parsed[it][1] or "s")
    z_unit = _norm_unit(height_unit) if height_unit is not None else _norm_unit(parsed[iz][1] or "m")
    t_row = None if time_unit is not None else header_row
    z_row = None if height_unit is not None else header_row
    tscale = _time_scale(path, t_row, t_unit if time_unit is None else time_unit,
                         "time_unit" if time_unit is not None else None)
    zscale = _height_scale(path, z_row, z_unit if height_unit is None else height_unit,
                           counts_per_m, "height_unit" if height_unit is not None else None)
    offset = _check_offset(path, height_offset)
    if data_lines is None:
        arr = _read_lean_numbers(path, header_row, delim, it, iz)
        if arr is not None:
            rows = np.arange(header_row + 1, header_row + 1 + arr.shape[0])
            meta.update(time_unit=t_unit, height_unit=z_unit)
            return _finish(path, arr[:, 0].copy(), arr[:, 1].copy(), rows, tscale, zscale, offset, z_unit, meta,
                           "row", parsed[iz][0])
        meta, header, header_row, delim, data_lines, complete = read_csv_lines(path, HopLogError)
    if not data_lines:
        raise HopLogError(path, header_row + 1, "no data rows after the header")

    n = len(data_lines)
    rows = np.fromiter((ln for ln, _ in data_lines), dtype=int, count=n)
    try:  # fast path (C parser); the slow loop below only runs to locate a problem
        arr = np.loadtxt([s for _, s in data_lines], delimiter=delim, usecols=(it, iz),
                         ndmin=2, dtype=float)
        t, z = arr[:, 0].copy(), arr[:, 1].copy()
    except (ValueError, IndexError):
        t, z = _slow_parse(path, data_lines, delim, it, iz, len(header), complete)
    meta.update(time_unit=t_unit, height_unit=z_unit)
    return _finish(path, t, z, rows, tscale, zscale, offset, z_unit, meta, "row", parsed[iz][0])


def _read_bag(reader, path, error=HopLogError, **options):
    """``reader(path, **options)`` when ``path`` is a ROS bag, else an error naming the
    bag-only options given for a CSV."""
    from .rosbag_io import BAG_SUFFIXES, is_bag

    if not is_bag(path):
        given = [k for k in ("topic", "field", "stamp") if options.get(k) is not None]
        raise error(path, None, f"{'/'.join(given)} given, but this is not a ROS bag "
                    f"({', '.join(BAG_SUFFIXES)} file or ROS 2 bag folder); a CSV log names its "
                    f"columns (time_column=, ..., CLI --time-col, ...)")
    return reader(path, **options)


#: logs at least this big (bytes) are parsed straight from the file (:func:`_read_lean_head`)
LEAN_BYTES = 4 << 20


def _read_lean_head(path: Path, head_bytes: int = 1 << 16):
    """``(meta, header, header_row, delim)`` of a big CSV from its first bytes, or None
    (a small file, unreadable, no header in the head): :func:`read_csv_lines` then reads it
    whole, with every error it names."""
    try:
        if path.stat().st_size < LEAN_BYTES:
            return None
        with open(path, "rb") as fh:
            head = fh.read(head_bytes)
        text = head.decode("utf-8-sig")
    except (OSError, UnicodeDecodeError):
        return None
    meta: dict[str, str] = {}
    for lineno, line in enumerate(text.split("\n")[:-1], start=1):  # whole lines only
        st = line.strip()
        if not st:
            continue
        if st.startswith("#"):
            body = st[1:].strip()
            if ":" in body:
                key, val = body.split(":", 1)
                meta[key.strip()] = val.strip()
            continue
        delim = next((c for c in (",", ";", "\t") if c in st), ",")
        return meta, st.split(delim), lineno, delim
    return None


def _read_lean_numbers(path: Path, header_row: int, delim: str, it: int, iz: int):
    """The ``(n, 2)`` time and height columns parsed by numpy straight from the file, or
    None when any line after the header is not a plain numeric row (a comment, a blank or
    short line, text, a truncated end): the caller then reads the file line by line and
    names the problem."""
    try:
        arr = np.loadtxt(path, delimiter=delim, usecols=(it, iz), skiprows=header_row, ndmin=2,
                         dtype=float, comments=None, encoding="utf-8")
        n_lines, last = 0, b"\n"
        with open(path, "rb") as fh:
            while chunk := fh.read(1 << 24):
                n_lines += chunk.count(b"\n")
                last = chunk[-1:]
    except (OSError, ValueError, IndexError, UnicodeDecodeError):
        return None
    n_lines += last != b"\n"  # a last line without its newline
    if arr.shape[0] != n_lines - header_row or arr.shape[0] == 0:  # blank lines were skipped
        return None
    return arr


def _slow_parse(path, data_lines, delim, it, iz, n_header, ends_with_newline):
    n = len(data_lines)
    t = np.empty(n)
    z = np.empty(n)
    ncol = max(it, iz) + 1
    for j, (lineno, s) in enumerate(data_lines):
        cells = s.split(delim)
        last = j == n - 1
        if len(cells) < ncol or (last and len(cells) < n_header):
            if last:
                raise HopLogError(
                    path, lineno,
                    f"truncated last line {s!r} ({len(cells)} of {n_header} columns"
                    f"{'' if ends_with_newline else ', no final newline'}): the logger "
                    f"stopped mid-write; delete this line",
                )
            raise HopLogError(path, lineno, f"expected at least {ncol} columns, found {len(cells)}")
        for col, dest, name in ((it, t, "time"), (iz, z, "height")):
            cell = cells[col].strip()
            try:
                v = float(cell)
            except ValueError:
                if last and not ends_with_newline:
                    raise HopLogError(path, lineno, f"truncated last line {s!r} ({name} value "
                                      f"{cell!r}, no final newline): the logger stopped "
                                      f"mid-write; delete this line") from None
                raise HopLogError(path, lineno, f"{name} value {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise HopLogError(path, lineno, f"{name} value is {cell} (NaN/Inf not allowed)")
            dest[j] = v
    return t, z


# ------------------------------------------------------------------------ coercion
_READ_OPTIONS = ("time_column", "height_column", "time_unit", "height_unit", "counts_per_m",
                 "height_offset", "topic", "field", "stamp")


def _is_synthetic(obj) -> bool:
    from .synthetic import SyntheticHopLog

    return isinstance(obj, SyntheticHopLog)


def _is_pair(obj) -> bool:
    if not isinstance(obj, (tuple, list)) or len(obj) != 2:
        return False
    a, b = obj
    if isinstance(a, (str, Path, HopLog)) or isinstance(b, (str, Path, HopLog)):
        return False
    return np.ndim(a) == 1 and np.ndim(b) == 1 and np.size(a) > 2


def _from_frame(df, opts: dict) -> HopLog:
    name = opts.pop("name", "<DataFrame>")
    raw = [str(c) for c in df.columns]
    parsed = [_split_header(h) for h in raw]
    it = _find_column(name, None, parsed, raw, opts.get("time_column"), TIME_ALIASES, "time")
    iz = _find_column(name, None, parsed, raw, opts.get("height_column"), HEIGHT_ALIASES, "height")
    tu = _unit(name, None, opts.get("time_unit"), parsed[it][1], raw[it], "time_unit") or "s"
    zu = _unit(name, None, opts.get("height_unit"), parsed[iz][1], raw[iz], "height_unit") or "m"
    cols = list(df.columns)
    try:
        t = np.asarray(df[cols[it]].to_numpy(), dtype=float)
        z = np.asarray(df[cols[iz]].to_numpy(), dtype=float)
    except (TypeError, ValueError) as exc:
        raise HopLogError(name, None, f"columns {raw[it]!r}/{raw[iz]!r} are not numeric: {exc}",
                          "sample") from None
    return HopLog.from_arrays(t, z, name=name, time_unit=tu, height_unit=zu,
                              counts_per_m=opts.get("counts_per_m"),
                              height_offset=opts.get("height_offset", 0.0))


def as_hop_log(obj: Any, **read_options) -> HopLog:
    """Coerce one log-like object to a :class:`HopLog` (SI units).

    Parameters
    ----------
    obj : str, pathlib.Path, HopLog, SyntheticHopLog, (t, z) pair, (n, 2) array or DataFrame
        A CSV path (read with :func:`read_hop_log`); a ``HopLog`` (returned as is); a
        ``SyntheticHopLog`` (its samples); two 1-D arrays ``(t, z)`` or an ``(n, 2)``
        array (converted with :meth:`HopLog.from_arrays`); or a data frame (anything with
        ``.columns`` and ``df[col].to_numpy()``, e.g. pandas, which is never imported
        here), whose columns are found like a CSV header's.
    **read_options
        ``time_column``, ``height_column`` (files and data frames), ``time_unit``,
        ``height_unit``, ``counts_per_m``, ``height_offset`` (files, arrays, data
        frames); ``name`` (arrays and data frames).  ``None`` values are ignored.

    Raises
    ------
    TypeError
        ``obj`` is none of these (the message names its type), or read options were
        given for a log that is already in SI units (``HopLog``, ``SyntheticHopLog``).
    HopLogError
        The data are not a usable log.
    """
    opts = _log_options(read_options)
    if isinstance(obj, HopLog) or _is_synthetic(obj):
        return _from_si_log(obj, opts)
    if isinstance(obj, (str, Path)):
        opts.pop("name", None)
        return read_hop_log(obj, **opts)
    if hasattr(obj, "columns") and not isinstance(obj, np.ndarray):
        return _from_frame(obj, opts)
    return _from_array_log(obj, opts)


def _log_options(read_options: dict) -> dict:
    """The read options given (not None, a zero ``height_offset`` dropped); TypeError for
    an unknown one."""
    opts = {k: v for k, v in read_options.items() if v is not None}
    if opts.get("height_offset") == 0.0:
        opts.pop("height_offset")
    unknown = set(opts) - set(_READ_OPTIONS) - {"name"}
    if unknown:
        raise TypeError(f"unknown read option(s) {sorted(unknown)}; expected {list(_READ_OPTIONS)}")
    return opts


def _from_si_log(obj, opts: dict) -> HopLog:
    """A ``HopLog`` as is, a ``SyntheticHopLog``'s samples; TypeError for read options."""
    given = sorted(k for k in opts if k != "name")
    if given:
        raise TypeError(f"read options {given} apply to files, arrays and data frames, but a "
                        f"{type(obj).__name__} is already in SI units")
    if isinstance(obj, HopLog):
        return obj
    return HopLog.from_arrays(obj.t, obj.z, name=opts.get("name", obj.path or "<synthetic>"))


def _from_array_log(obj, opts: dict) -> HopLog:
    """A ``(t, z)`` pair or an ``(n, 2)`` array as a log; TypeError for anything else."""
    for col in ("time_column", "height_column", "topic", "field", "stamp"):
        if col in opts:
            raise TypeError(f"{col} applies to files and data frames, not to arrays")
    if isinstance(obj, np.ndarray) and obj.ndim == 2 and obj.shape[1] == 2:
        return HopLog.from_arrays(obj[:, 0], obj[:, 1], **opts)
    if _is_pair(obj):
        return HopLog.from_arrays(obj[0], obj[1], **opts)
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        raise TypeError(f"got a {type(obj).__name__} of two {type(obj[0]).__name__}s: pass (t, z) "
                        f"as two 1-D arrays of more than 2 samples, or several logs as a list")
    raise TypeError(f"cannot use a {type(obj).__name__} as a hop log: give a CSV path, a HopLog, "
                    f"a SyntheticHopLog, a (t, z) pair of arrays or a DataFrame")


def as_hop_logs(logs: Any, **read_options) -> list[HopLog]:
    """Coerce one log-like object or a sequence of them to a list of :class:`HopLog`.

    A ``(t, z)`` pair of numeric arrays counts as one log; any other list or tuple as
    several.  Options as :func:`as_hop_log` (applied to every log).
    """
    single = (str, Path, HopLog)
    if isinstance(logs, single) or _is_synthetic(logs) or _is_pair(logs) or (
            hasattr(logs, "columns") and not isinstance(logs, np.ndarray)) or (
            isinstance(logs, np.ndarray) and logs.ndim == 2):
        return [as_hop_log(logs, **read_options)]
    try:
        items = list(logs)
    except TypeError:
        raise TypeError(f"cannot use a {type(logs).__name__} as hop logs: give a CSV path, a HopLog, "
                        f"a SyntheticHopLog, a (t, z) pair, a DataFrame or a list of them") from None
    if not items:
        raise ValueError("no logs given")
    return [as_hop_log(x, **read_options) for x in items]
