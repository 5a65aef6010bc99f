"""Reading planar running logs: hip position, leg angle and (optionally) torque, leg length
and a contact signal, as a real planarizer rig logs them.

CSV format as the hop logs (:mod:`slipcas.identification.log_io`): optional ``#`` comment
lines (``# key: value`` is metadata), one header line, numeric rows; a comma, semicolon
or tab delimiter.  Columns are found by name (case-insensitive) or given with the
``*_column`` options; units are written in brackets or parentheses in the header, or
given with the ``*_unit`` options (which override the header); without either SI is
assumed:

==========  ==============================  =====================  =========
quantity    default names                   units                  required
==========  ==============================  =====================  =========
time        ``time``, ``t``, ``timestamp``  ``s``, ``ms``, ``us``  yes
y           ``y``, ``x`` (horizontal hip)   ``m``, ``mm``          yes
z           ``z``, ``height``               ``m``, ``mm``          yes
theta       ``theta``, ``angle``            ``rad``, ``deg``       yes
tau         ``tau``, ``torque``             ``N m``, ``mN m``      no
rho         ``rho``, ``leg_length``         ``m``, ``mm``          no
contact     ``contact``, ``stance``         0/1                    no
==========  ==============================  =====================  =========

e.g. ``time [s],y [m],z [m],theta [rad],tau [N m]``.  Every problem raises
:class:`RunLogError` (a :class:`~slipcas.identification.HopLogError`, so a
``ValueError``) naming the file, the 1-based line (``row``; arrays: ``sample``) and the
reason; lengths that cannot be metres raise :class:`~slipcas.identification.UnitError`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Union

import numpy as np

from ..log_io import (
    MAX_PLAUSIBLE_HEIGHT_M,
    TIME_UNITS,
    HopLogError,
    SampledLog,
    UnitError,
    _norm_unit,
    _split_header,
    read_csv_lines,
)

__all__ = ["RunLog", "RunLogError", "read_run_log", "as_run_logs", "COLUMNS", "LENGTH_UNITS",
           "ANGLE_UNITS", "TORQUE_UNITS", "MIN_RUN_SAMPLES"]

PathLike = Union[str, Path]

#: Metres per unit of a length column.
LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
#: Radians per unit of the angle column.
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
#: Newton metres per unit of the torque column.
TORQUE_UNITS = {"n m": 1.0, "nm": 1.0, "n*m": 1.0, "n.m": 1.0, "mn m": 1e-3, "mnm": 1e-3}
#: Column aliases, by quantity (first alias is the canonical name).
COLUMNS = {
    "time": ("time", "t", "timestamp"),
    "y": ("y", "x", "horizontal"),
    "z": ("z", "height"),
    "theta": ("theta", "angle", "leg_angle"),
    "tau": ("tau", "torque", "hip_torque"),
    "rho": ("rho", "leg_length", "leg"),
    "contact": ("contact", "stance"),
}
_REQUIRED = ("time", "y", "z", "theta")
_KIND = {"time": "time", "y": "length", "z": "length", "rho": "length", "theta": "angle",
         "tau": "torque", "contact": "flag"}
_UNIT_TABLES = {"time": TIME_UNITS, "length": LENGTH_UNITS, "angle": ANGLE_UNITS,
                "torque": TORQUE_UNITS, "flag": {"": 1.0, "-": 1.0, "1": 1.0, "bool": 1.0}}
_DEFAULT_UNIT = {"time": "s", "length": "m", "angle": "rad", "torque": "N m", "flag": ""}
#: A running log needs at least this many samples.
MIN_RUN_SAMPLES = 10
#: Leg angles beyond this (rad) cannot be a leg angle: degrees read as radians.
MAX_PLAUSIBLE_ANGLE = math.pi / 2


class RunLogError(HopLogError):
    """A running log that cannot be used (file, row and reason in the message)."""


@dataclass
class RunLog(SampledLog):
    """A planar running log in SI units.

    Attributes
    ----------
    path : str
        Source file, or the name of an array log.
    t : numpy.ndarray
        Sample times, s, strictly increasing.
    y, z : numpy.ndarray
        Horizontal and vertical hip position, m.
    theta : numpy.ndarray
        Leg angle from vertical, rad (negative: toe ahead of the hip).
    tau, rho, contact : numpy.ndarray or None
        Hip torque (N m), leg length (m) and contact flag (1 in stance), when logged.
    rows : numpy.ndarray
        1-based file line (arrays: sample number) of each sample, for messages.
    meta : dict
        ``# key: value`` comments and the units read (``time_unit``, ``height_unit``, ...).
    row_label : str
        ``"row"`` or ``"sample"``.
    """

    path: str
    t: np.ndarray
    y: np.ndarray
    z: np.ndarray
    theta: np.ndarray
    tau: np.ndarray | None = None
    rho: np.ndarray | None = None
    contact: np.ndarray | None = None
    rows: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    meta: dict = field(default_factory=dict)
    row_label: str = "row"
    error_class: ClassVar[type] = RunLogError


    @classmethod
    def from_arrays(cls, t: Any, y: Any, z: Any, theta: Any, *, tau: Any = None, rho: Any = None,
                    contact: Any = None, name: str = "<arrays>", time_unit: str = "s",
                    length_unit: str = "m", angle_unit: str = "rad",
                    torque_unit: str = "N m") -> "RunLog":
        """A log from arrays (1-D, equal length) in the given units.

        Raises
        ------
        RunLogError
            Not numeric 1-D arrays of equal length, too few samples, NaN/Inf, time not
            strictly increasing, unknown units (the message names the 1-based sample).
        UnitError
            Lengths or angles that cannot be in the units given.
        """
        name = str(name)
        raw = {"time": t, "y": y, "z": z, "theta": theta, "tau": tau, "rho": rho, "contact": contact}
        units = {"time": time_unit, "length": length_unit, "angle": angle_unit, "torque": torque_unit,
                 "flag": ""}
        cols: dict[str, np.ndarray] = {}
        n: int | None = None
        for q, v in raw.items():
            if v is None:
                continue
            try:
                a = np.array(v, dtype=float)
            except (TypeError, ValueError):
                raise RunLogError(name, None, f"{q} must be a 1-D array of numbers, got "
                                  f"{type(v).__name__}", "sample") from None
            if a.ndim != 1:
                raise RunLogError(name, None, f"{q} must be 1-D, got shape {a.shape}", "sample")
            if n is not None and a.size != n:
                raise RunLogError(name, None, f"{q} has {a.size} samples but time has {n}", "sample")
            n = a.size
            cols[q] = a
        if n is None:
            raise RunLogError(name, None, "no arrays given (time t, y and z are required)", "sample")
        scales = {q: _scale(name, None, _KIND[q], units[_KIND[q]], q, "sample") for q in cols}
        meta = {"time_unit": time_unit, "height_unit": length_unit, "angle_unit": angle_unit,
                "torque_unit": torque_unit}
        return _finish(name, cols, scales, np.arange(1, n + 1), meta, "sample",
                       {q: q for q in cols}, {q: units[_KIND[q]] for q in cols})


def _scale(path, row, kind: str, unit: str | None, what: str, row_label="row") -> float:
    u = _norm_unit(unit) if unit is not None else _DEFAULT_UNIT[kind]
    u = " ".join(u.replace("·", " ").split())
    table = _UNIT_TABLES[kind]
    if u not in table:
        choices = {"time": "s, ms or us", "length": "m or mm", "angle": "rad or deg",
                   "torque": "N m or mN m", "flag": "none (0/1)"}[kind]
        raise RunLogError(path, row, f"unknown unit [{unit}] of the {what} column; use {choices}",
                          row_label)
    return table[u]


def _finish(path, cols, scales, rows, meta, row_label, names, units) -> RunLog:
    n = cols["time"].size
    if n < MIN_RUN_SAMPLES:
        raise RunLogError(path, int(rows[0]) if n else None,
                          f"only {n} sample(s): a running log needs at least {MIN_RUN_SAMPLES}", row_label)
    for q, a in cols.items():
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            j = int(bad[0])
            raise RunLogError(path, int(rows[j]), f"{names[q]} value is {a[j]} (NaN/Inf not allowed)",
                              row_label)
    si = {q: a * scales[q] for q, a in cols.items()}
    t = si["time"]
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        j = int(bad[0]) + 1
        what = "time not increasing (duplicate time)" if dt[j - 1] == 0 else "time not increasing"
        raise RunLogError(path, int(rows[j]), f"{what}: {t[j]:.9g} s after {t[j - 1]:.9g} s "
                          f"({row_label} {rows[j - 1]}); sample times must be strictly increasing",
                          row_label)
    for q in ("z", "rho"):
        if q in si and _norm_unit(units[q] or "m") == "m":
            big = np.flatnonzero(np.abs(si[q]) > MAX_PLAUSIBLE_HEIGHT_M)
            if big.size:
                j = int(big[0])
                raise UnitError(path, int(rows[j]),
                                f"{names[q]} value {si[q][j]:.6g} m is implausible for a hopping robot "
                                f"(> {MAX_PLAUSIBLE_HEIGHT_M:g} m): the column looks like millimetres; "
                                f"label it '{q} [mm]' or give length_unit='mm'", row_label)
    big = np.flatnonzero(np.abs(si["theta"]) >= MAX_PLAUSIBLE_ANGLE)
    if big.size:
        j = int(big[0])
        hint = (" the column looks like degrees; label it 'theta [deg]' or give angle_unit='deg'"
                if np.max(np.abs(si["theta"])) < 90 and _norm_unit(units["theta"] or "rad") == "rad"
                else " the leg points below the hip's horizon")
        raise UnitError(path, int(rows[j]), f"{names['theta']} value {si['theta'][j]:.6g} rad is not a "
                        f"leg angle in (-pi/2, pi/2):{hint}", row_label)
    if "contact" in si:
        c = si["contact"]
        bad = np.flatnonzero((c != 0) & (c != 1))
        if bad.size:
            j = int(bad[0])
            raise RunLogError(path, int(rows[j]), f"{names['contact']} value {c[j]:g} is not 0 or 1",
                              row_label)
    return RunLog(path=str(path), t=t, y=si["y"], z=si["z"], theta=si["theta"], tau=si.get("tau"),
                  rho=si.get("rho"), contact=si.get("contact"), rows=np.asarray(rows), meta=meta,
                  row_label=row_label)


def read_run_log(
    path: PathLike,
    *,
    time_column: str | None = None,
    y_column: str | None = None,
    z_column: str | None = None,
    theta_column: str | None = None,
    tau_column: str | None = None,
    rho_column: str | None = None,
    contact_column: str | None = None,
    time_unit: str | None = None,
    length_unit: str | None = None,
    angle_unit: str | None = None,
    torque_unit: str | None = None,
    topic: str | None = None,
    field: Any = None,
    stamp: str | None = None,
) -> RunLog:
    """Read a planar running CSV log (columns and units: see the module text), or a ROS bag.

    Parameters
    ----------
    path : str or pathlib.Path
        CSV file.
    time_column, y_column, z_column, theta_column, tau_column, rho_column, contact_column : str, optional
        Column names overriding the default aliases (a named optional column must exist).
    time_unit : {"s", "ms", "us"}, optional
    length_unit : {"m", "mm"}, optional
        Unit of ``y``, ``z`` and ``rho``.
    angle_unit : {"rad", "deg"}, optional
    torque_unit : {"N m", "mN m"}, optional
        Each overrides the header's bracket unit (default: the header's, else SI).
    topic, field, stamp : optional
        For a ROS bag (``.bag``, ``.db3``, ``.mcap`` or a ROS 2 bag folder): the default
        topic, ``{quantity: "PATH" or "/topic:PATH"}`` for ``y``, ``z``, ``theta`` (and
        ``tau``, ``rho``, ``contact``) and ``"header"`` or ``"receive"`` stamps; the samples
        are the ``z`` topic's, other topics are interpolated onto them (see
        :mod:`slipcas.identification.rosbag_io`; needs ``slipcas[ros]``).

    Returns
    -------
    RunLog

    Raises
    ------
    RunLogError
        File missing or unreadable, no header or data rows, a missing required column,
        unknown units, non-numeric, NaN/Inf or truncated values, time not strictly
        increasing, contact values other than 0/1; the message names file, row, reason.
    UnitError
        Lengths that look like millimetres read as metres, angles like degrees read as
        radians.
    """
    from ..log_io import _read_bag
    from ..rosbag_io import is_bag, read_bag_run_log

    if topic is not None or field is not None or stamp is not None or is_bag(path):
        columns = {"time_column": time_column, "y_column": y_column, "z_column": z_column,
                   "theta_column": theta_column, "tau_column": tau_column, "rho_column": rho_column,
                   "contact_column": contact_column}
        return _read_bag(read_bag_run_log, path, RunLogError, topic=topic, field=field, stamp=stamp,
                         time_unit=time_unit, length_unit=length_unit, angle_unit=angle_unit,
                         torque_unit=torque_unit, **columns)
    path = Path(path)
    meta, header, header_row, delim, data, complete = read_csv_lines(path, RunLogError)
    parsed = [_split_header(h) for h in header]
    overrides = {"time": time_column, "y": y_column, "z": z_column, "theta": theta_column,
                 "tau": tau_column, "rho": rho_column, "contact": contact_column}
    idx: dict[str, int] = {}
    for q, aliases in COLUMNS.items():
        want = overrides[q]
        found = None
        if want is not None:
            w = str(want).strip().lower()
            found = next((i for i, (b, _) in enumerate(parsed) if b == w or header[i].strip().lower() == w),
                         None)
            if found is None:
                raise RunLogError(path, header_row, f"missing {q} column {want!r}; header has {header}")
        else:
            found = next((i for a in aliases for i, (b, _) in enumerate(parsed) if b == a), None)
            if found is None and q in _REQUIRED:
                raise RunLogError(path, header_row,
                                  f"missing {q} column: expected one of {list(aliases)} with its unit "
                                  f"in brackets (e.g. '{aliases[0]} [{_DEFAULT_UNIT[_KIND[q]]}]') or "
                                  f"give {q}_column=...; header has {header}")
        if found is not None:
            idx[q] = found
    given = {"time": time_unit, "length": length_unit, "angle": angle_unit, "torque": torque_unit,
             "flag": None}
    units, scales = {}, {}
    for q, i in idx.items():
        kind = _KIND[q]
        u = given[kind] if given[kind] is not None else parsed[i][1]
        scales[q] = _scale(path, None if given[kind] is not None else header_row, kind, u,
                           header[i].strip())
        units[q] = u if u is not None else _DEFAULT_UNIT[kind]
    if not data:
        raise RunLogError(path, header_row + 1, "no data rows after the header")
    n = len(data)
    rows = np.fromiter((ln for ln, _ in data), dtype=int, count=n)
    order = list(idx)
    try:
        arr = np.loadtxt([s for _, s in data], delimiter=delim, usecols=[idx[q] for q in order],
                         ndmin=2, dtype=float)
    except (ValueError, IndexError):
        arr = _slow_parse(path, data, delim, [idx[q] for q in order], [header[idx[q]].strip() for q in order],
                          len(header), complete)
    cols = {q: arr[:, j].copy() for j, q in enumerate(order)}
    meta.update(time_unit=units["time"], height_unit=units["z"], angle_unit=units["theta"])
    if "tau" in units:
        meta["torque_unit"] = units["tau"]
    names = {q: header[i].strip() for q, i in idx.items()}
    return _finish(path, cols, scales, rows, meta, "row", names, units)


def _slow_parse(path, data, delim, cols, names, n_header, ends_with_newline) -> np.ndarray:
    """Locate the first bad cell (only runs when the fast parser fails)."""
    out = np.empty((len(data), len(cols)))
    need = max(cols) + 1
    for j, (lineno, s) in enumerate(data):
        cells = s.split(delim)
        last = j == len(data) - 1
        if len(cells) < need or (last and len(cells) < n_header):
            if last:
                raise RunLogError(path, lineno, f"truncated last line {s!r} ({len(cells)} of {n_header} "
                                  f"columns): the logger stopped mid-write; delete this line")
            raise RunLogError(path, lineno, f"expected {n_header} columns, found {len(cells)}")
        for c, (col, name) in enumerate(zip(cols, names)):
            cell = cells[col].strip()
            try:
                out[j, c] = float(cell)
            except ValueError:
                if last and not ends_with_newline:
                    raise RunLogError(path, lineno, f"truncated last line {s!r} ({name} value {cell!r}, "
                                      f"no final newline): delete this line") from None
                raise RunLogError(path, lineno, f"{name} value {cell!r} is not a number") from None
    return out


def as_run_logs(logs: Any, **read_options) -> list[RunLog]:
    """One log-like object (a path or a :class:`RunLog`) or a sequence of them, as a list.

    Raises
    ------
    TypeError
        An entry that is neither a path nor a RunLog.
    ValueError
        No logs given.
    """
    if isinstance(logs, (str, Path, RunLog)) or hasattr(logs, "run_log"):
        logs = [logs]
    items = list(logs)
    if not items:
        raise ValueError("no running logs given")
    out = []
    for x in items:
        if isinstance(x, RunLog):
            out.append(x)
        elif hasattr(x, "run_log"):  # a SyntheticRunLog
            out.append(x.run_log)
        elif isinstance(x, (str, Path)):
            out.append(read_run_log(x, **read_options))
        else:
            raise TypeError(f"cannot use a {type(x).__name__} as a running log: give a CSV path or a "
                            f"RunLog (RunLog.from_arrays(...))")
    return out
