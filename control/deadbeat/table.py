"""Deadbeat control tables: the deadbeat control on a 4-D grid of current apex
``(z, ydot)`` and goal ``(z*, ydot*)`` at fixed ``(k, d)``, saved to CSV / ``.npz``, and
a multilinear lookup controller over it (:class:`DeadbeatTable`) for embedded use.

Cells are solved in batches through ``Function.map`` (no Python loop per cell);
cells whose Newton solve fails go through the Ipopt fallback of
:class:`~slipcas.control.Deadbeat` (unless ``fallback=False``) and, if still
infeasible, are stored as NaN controls with the reason.

SLIP lookup: one of ``rho_td``, ``rho_lo`` is ``rho0`` in every cell, which is not a
quantity to interpolate across the inject/remove boundary. The table also stores
``rho_lo_eff = L_f + min(s, 0)`` (``L_f`` the map's force-liftoff length, where a latch
starts to act), continuous across the boundary; the lookup returns ``rho_lo = rho0``
when all 16 surrounding cells inject and the interpolated ``rho_lo_eff`` otherwise.

Next to an infeasible cell the lookup interpolates over the feasible corners only
(the missing corners filled by an affine fit over the feasible ones), or with ``refine=True`` solves the deadbeat exactly on the
table's map; :attr:`DeadbeatTable.last_lookup` (a :class:`LookupInfo`) says which.

The default map is the exact one: a table is built offline, so the cost of the exact
map is paid once. ``map="approx"`` (the AAS) builds faster, but its controls miss the
goal on the exact map by the AAS error; every build checks a few feasible grid cells on
the exact map and stores the largest miss in ``info["exact_miss"]``.
"""
from __future__ import annotations

import csv
import functools
import itertools
import json
import math
import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slipcas.arguments import ArrayLike, as_vector, check_parameters
from slipcas.cluster import run_tasks
from slipcas.control.deadbeat.solver import Deadbeat, DeadbeatLimits, DeadbeatStatus, InfeasibleGoal
from slipcas.errors import ArgumentError, SlipcasError
from slipcas.figures import PlotTarget, plot_to, short_repr
from slipcas.models.base import HopperModel
from slipcas.models.registry import model_class, model_names
from slipcas.progress import Progress
from slipcas.vocabulary import renamed_argument

__all__ = ["DeadbeatTable", "LookupInfo", "TableFileError", "build_table"]

AXES = ("z", "ydot", "z_goal", "ydot_goal")
AXIS_UNITS = ("m", "m/s", "m", "m/s")
_CHUNK = 2000
#: a table build is split into about this many tasks (the progress bar's steps) ...
PROGRESS_CHUNKS = 20
#: ... of at least this many cells each (the batched solve's overhead per call is small)
MIN_CHUNK = 16
#: feasible cells checked on the exact map after a build (``info["exact_miss"]``)
MISS_CHECK_CELLS = 32
METHODS = ("newton", "nlp", "infeasible")


class TableFileError(SlipcasError, ValueError):
    """A table file that cannot be loaded: unreadable, truncated, a missing field or a
    field with impossible values. The message names the file and the field."""


@dataclass(frozen=True)
class LookupInfo:
    """How the last lookup of a :class:`DeadbeatTable` was answered.

    Attributes
    ----------
    method : {"interpolated", "feasible_corners", "refined"}
        ``"interpolated"``: multilinear over every surrounding cell; ``"feasible_corners"``:
        some surrounding cells are infeasible, interpolated from the feasible ones only
        (the infeasible corners' values from an affine least-squares fit over the
        feasible corners; less accurate than a full cell); ``"refined"``: the deadbeat
        solved on the table's map (``refine=True`` next to an infeasible cell).
    corners : int
        Surrounding cells with non-zero weight.
    infeasible_corners : int
        Of these, how many are infeasible.
    """

    method: str
    corners: int
    infeasible_corners: int


@dataclass
class DeadbeatTable:
    """A deadbeat control table and its multilinear lookup.

    Call as ``table(X, X_goal) -> u`` (numpy (3,)); raises ``ValueError`` outside the
    grid and :class:`InfeasibleGoal` when a surrounding cell is infeasible.

    Attributes
    ----------
    model_name : str
        The model's ``name`` (``"slip"``, ``"tdslip"`` or another in :func:`slipcas.models.registry.model_names`).
    constants : dict
        ``m`` (kg), ``rho0`` (m), ``g`` (m/s^2).
    p : numpy.ndarray
        ``[k, d]`` (N/m, N s/m) the table was built for.
    map_kind : str
        ``"approx"`` or ``"exact"``.
    axes : list of numpy.ndarray
        Grid of ``z`` (m), ``ydot`` (m/s), ``z_goal`` (m), ``ydot_goal`` (m/s).
    u : numpy.ndarray, shape (nz, nyd, nzg, nydg, 3)
        Controls (NaN in infeasible cells).
    X_reached : numpy.ndarray, shape (..., 2)
        The map's next apex under ``u`` (or the closest reachable apex, or NaN).
    residual : numpy.ndarray
        Relative apex error of each cell.
    method : numpy.ndarray of str
        ``"newton"``, ``"nlp"`` or ``"infeasible"``.
    reason : numpy.ndarray of str
        Empty for solved cells, the failure reason otherwise.
    rho_lo_eff : numpy.ndarray or None
        SLIP: continuous latch length for interpolation (see module docstring).
    info : dict
        Build counts, limits and ``exact_miss``: ``points`` feasible grid cells checked on
        the exact map, ``z_max``, ``ydot_max`` the largest relative miss of the goal height
        and speed there (fractions; about 1e-10 for an exact table, percent for an AAS one).
    last_lookup : LookupInfo or None
        How the last call was answered (see :class:`LookupInfo`).
    """

    model_name: str
    constants: dict
    p: np.ndarray
    map_kind: str
    axes: list
    u: np.ndarray
    X_reached: np.ndarray
    residual: np.ndarray
    method: np.ndarray
    reason: np.ndarray
    rho_lo_eff: np.ndarray | None = None
    build_seconds: float = 0.0
    info: dict = field(default_factory=dict)
    last_lookup: LookupInfo | None = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ io
    def _model_class(self):
        """The table's model class: the builder's model's, else the registered one."""
        built = self.__dict__.get("_model")
        if built is not None:
            return type(built)
        return model_class(self.model_name)

    @property
    def control_names(self) -> tuple[str, str, str]:
        """Names of the 3 controls (the model's ``control_names``)."""
        return tuple(self._model_class().control_names)

    @property
    def control_units(self) -> tuple[str, str, str]:
        """Units of the 3 controls (the model's ``control_units``)."""
        return tuple(self._model_class().control_units)

    @property
    def feasible(self) -> np.ndarray:
        """Boolean grid: the cell's control reaches its goal."""
        return np.all(np.isfinite(self.u), axis=-1)

    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Write ``<stem>.csv`` (one row per cell, units in the header) and
        ``<stem>.npz``; return both paths."""
        path = Path(path)
        stem = path.with_suffix("") if path.suffix in (".csv", ".npz") else path
        csv_path, npz_path = stem.with_suffix(".csv"), stem.with_suffix(".npz")
        self.write_csv(csv_path)
        self.write_npz(npz_path)
        return csv_path, npz_path

    def write_npz(self, path: str | Path) -> None:
        """Write the table to ``path`` (``.npz``, loadable with :meth:`load`)."""
        arrays = dict(u=self.u, X_reached=self.X_reached, residual=self.residual,
                      method=self.method.astype(str), reason=self.reason.astype(str), p=self.p,
                      **{f"axis_{a}": ax for a, ax in zip(AXES, self.axes)})
        if self.rho_lo_eff is not None:
            arrays["rho_lo_eff"] = self.rho_lo_eff
        meta = dict(model=self.model_name, constants=self.constants, map=self.map_kind,
                    build_seconds=self.build_seconds, info=self.info)
        with open(path, "wb") as fh:  # an open file: numpy would otherwise append ".npz" to the name
            np.savez_compressed(fh, meta=json.dumps(meta), **arrays)

    def write_csv(self, path: str | Path) -> None:
        names = [f"{a} [{u}]" for a, u in zip(AXES, AXIS_UNITS)]
        names += ["k [N/m]", "d [N s/m]"]
        names += [f"{n} [{u}]" for n, u in zip(self.control_names, self.control_units)]
        names += ["z_reached [m]", "ydot_reached [m/s]", "residual [-]", "method", "reason"]
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            for idx in itertools.product(*(range(len(a)) for a in self.axes)):
                row = [f"{self.axes[i][j]:.10g}" for i, j in enumerate(idx)]
                row += [f"{self.p[0]:.10g}", f"{self.p[1]:.10g}"]
                row += ["" if not math.isfinite(v) else f"{v:.12g}" for v in self.u[idx]]
                row += ["" if not math.isfinite(v) else f"{v:.12g}" for v in self.X_reached[idx]]
                row += [f"{self.residual[idx]:.3g}", str(self.method[idx]), str(self.reason[idx])]
                w.writerow(row)

    @classmethod
    def load(cls, path: str | Path) -> "DeadbeatTable":
        """Load a table from its ``.npz`` (a ``.csv`` path loads its ``.npz`` sibling).

        Every field is checked (see :meth:`validate`).

        Raises
        ------
        FileNotFoundError
            No such file.
        TableFileError
            (a ``ValueError``) the file is not a readable table (truncated, empty, not an
            ``.npz``), lacks a field, or a field has an impossible shape or value; the
            message names the file and the field.
        """
        import zipfile

        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        if not path.exists():
            raise FileNotFoundError(f"deadbeat table {path} does not exist")
        try:
            z = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise TableFileError(f"{path}: not a readable deadbeat table (.npz): {exc}") from None
        if not hasattr(z, "files"):
            raise TableFileError(f"{path}: not a deadbeat table (.npz archive), it holds one array")

        def get(name: str, required: bool = True):
            if name not in z.files:
                if not required:
                    return None
                raise TableFileError(f"{path}: field {name!r} is missing")
            try:
                return z[name]
            except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
                raise TableFileError(f"{path}: field {name!r} is unreadable (truncated file?): {exc}") from None

        with z:
            meta = _parse_meta(path, get("meta"))
            arrays = {name: get(name) for name in ("p", "u", "X_reached", "residual", "method", "reason")}
            axes = [get(f"axis_{a}") for a in AXES]
            rho_lo_eff = get("rho_lo_eff", required=False)
        table = cls(
            model_name=meta["model"], constants=meta["constants"], p=arrays["p"], map_kind=meta["map"],
            axes=axes, u=arrays["u"], X_reached=arrays["X_reached"], residual=arrays["residual"],
            method=arrays["method"], reason=arrays["reason"], rho_lo_eff=rho_lo_eff,
            build_seconds=meta.get("build_seconds", 0.0), info=meta.get("info", {}),
        )
        table.validate(str(path))
        return table

    def validate(self, source: str = "table") -> None:
        """Check every field; :class:`TableFileError` ``"SOURCE: field ...: problem"``.

        Model name and map kind known; constants ``m``, ``rho0``, ``g`` positive finite;
        ``p = [k > 0, d >= 0]``; axes 1-D, finite, strictly increasing (heights positive);
        array shapes consistent with the axes; controls either all finite or all NaN per
        cell, NaN exactly in the cells marked infeasible, inside the physical ranges (leg
        angle in (-pi/2, pi/2) rad; SLIP lengths in (0, rho0] m; TD-SLIP ``t_f > 0`` s).
        """
        bad = functools.partial(_bad_field, source)
        self._validate_meta(bad)
        shape = self._validate_axes(bad)
        self._validate_arrays(bad, shape)
        ok = self._validate_controls(bad)
        if self._model_class().has_latch:
            self._validate_latch(bad, shape, ok)

    def _validate_meta(self, bad) -> None:
        """Model name, map kind, constants and ``p``."""
        if self.__dict__.get("_model") is None and self.model_name not in model_names():
            raise bad("meta.model", f"must be {' or '.join(repr(n) for n in model_names())}, got {self.model_name!r}")
        if self.map_kind not in ("approx", "exact"):
            raise bad("meta.map", f"must be 'approx' or 'exact', got {self.map_kind!r}")
        if not isinstance(self.constants, dict):
            raise bad("meta.constants", "must be a mapping of m, rho0, g")
        for key, unit in (("m", "kg"), ("rho0", "m"), ("g", "m/s^2")):
            v = self.constants.get(key)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise bad(f"meta.constants.{key}", f"must be a positive number [{unit}], got {v!r}")
        p = np.asarray(self.p)
        if p.shape != (2,) or p.dtype.kind not in "fi":
            raise bad("p", f"must be [k > 0 N/m, d >= 0 N s/m], got {p!r}")
        try:
            check_parameters(p[0], p[1])
        except ArgumentError as exc:
            raise bad("p", str(exc)) from None

    def _validate_axes(self, bad) -> tuple:
        """The axes; returns the grid's shape."""
        shape = []
        for name, unit, ax in zip(AXES, AXIS_UNITS, self.axes):
            ax = np.asarray(ax)
            if ax.ndim != 1 or ax.size < 1 or ax.dtype.kind not in "fi" or not np.all(np.isfinite(ax)):
                raise bad(f"axis_{name}", f"must be a non-empty 1-D array of finite values [{unit}]")
            if ax.size > 1 and not np.all(np.diff(ax) > 0):
                raise bad(f"axis_{name}", f"must be strictly increasing [{unit}], got {ax}")
            if name.startswith("z") and ax[0] <= 0:
                raise bad(f"axis_{name}", f"apex heights must be positive [m], got {ax[0]}")
            shape.append(ax.size)
        return tuple(shape)

    def _validate_arrays(self, bad, shape: tuple) -> None:
        """The shapes and dtypes of the per-cell arrays."""
        for name, arr, tail in (("u", self.u, (3,)), ("X_reached", self.X_reached, (2,)),
                                ("residual", self.residual, ()), ("method", self.method, ()),
                                ("reason", self.reason, ())):
            arr = np.asarray(arr)
            if arr.shape != shape + tail:
                raise bad(name, f"shape {arr.shape} does not match the axes, expected {shape + tail}")
            if name in ("method", "reason") and arr.dtype.kind != "U":
                raise bad(name, f"must hold strings, got dtype {arr.dtype}")
            if name in ("u", "X_reached", "residual") and arr.dtype.kind != "f":
                raise bad(name, f"must hold floats, got dtype {arr.dtype}")

    def _validate_controls(self, bad) -> np.ndarray:
        """The controls against the methods and the physical ranges; returns the feasible cells."""
        u = np.asarray(self.u)
        if np.any(np.isinf(u)):
            raise bad("u", "holds an infinite control")
        nan = np.isnan(u)
        if np.any(nan.any(axis=-1) != nan.all(axis=-1)):
            raise bad("u", "a cell has some controls NaN and others not")
        unknown = set(np.unique(self.method)) - set(METHODS)
        if unknown:
            raise bad("method", f"unknown values {sorted(unknown)}; expected {METHODS}")
        if np.any(nan.all(axis=-1) != (np.asarray(self.method) == "infeasible")):
            raise bad("u", "NaN controls must be exactly the cells whose method is 'infeasible'")
        ok = ~nan.all(axis=-1)
        uf = u[ok]
        if uf.size:
            if not np.all(np.abs(uf[:, 0]) < math.pi / 2):
                raise bad("u", "touchdown angle theta_td outside (-pi/2, pi/2) rad")
            problem = self.model.control_range_problem(uf)
            if problem is not None:
                raise bad("u", problem)
        return ok

    def _validate_latch(self, bad, shape: tuple, ok: np.ndarray) -> None:
        """``rho_lo_eff`` of a table of a model with a latch."""
        if self.rho_lo_eff is None:
            raise bad("rho_lo_eff", "is missing (required for a SLIP table)")
        lo = np.asarray(self.rho_lo_eff)
        if lo.shape != shape or lo.dtype.kind != "f":
            raise bad("rho_lo_eff", f"shape {lo.shape} does not match the axes, expected {shape}")
        if np.any(~np.isfinite(lo[ok])):
            raise bad("rho_lo_eff", "not finite in a feasible cell")

    # ------------------------------------------------------------------ lookup
    def _corners(self, q: np.ndarray):
        """Lower indices and weights of point ``q`` (4,) on each axis."""
        idx, wts = [], []
        for a, (name, unit, ax, v) in enumerate(zip(AXES, AXIS_UNITS, self.axes, q)):
            if len(ax) == 1:
                if abs(v - ax[0]) > 1e-12 * max(1.0, abs(ax[0])):
                    raise ValueError(f"{name} = {v:.6g} {unit} is off the one-point table axis {ax[0]:.6g} {unit}")
                idx.append(0)
                wts.append(0.0)
                continue
            if not ax[0] - 1e-12 <= v <= ax[-1] + 1e-12:
                raise ValueError(f"{name} = {v:.6g} {unit} is outside the table range "
                                 f"[{ax[0]:.6g}, {ax[-1]:.6g}] {unit}")
            i = int(np.clip(np.searchsorted(ax, v, side="right") - 1, 0, len(ax) - 2))
            idx.append(i)
            wts.append(float(np.clip((v - ax[i]) / (ax[i + 1] - ax[i]), 0.0, 1.0)))
        return idx, wts

    def __call__(self, X: ArrayLike, X_goal: ArrayLike, refine: bool = False) -> np.ndarray:
        """The interpolated control ``u`` (3,) for apex ``X`` and goal ``X_goal`` (m, m/s).

        Next to an infeasible cell: interpolated over the feasible surrounding cells, or
        with ``refine=True`` the deadbeat solved on the table's map. How it was answered
        is stored in :attr:`last_lookup` (see :meth:`lookup`, which also returns it).
        """
        u, self.last_lookup = self.lookup(X, X_goal, refine=refine)
        return u

    def lookup(self, X: ArrayLike, X_goal: ArrayLike, refine: bool = False) -> tuple[np.ndarray, LookupInfo]:
        """The control ``u`` (3,) for apex ``X`` and goal ``X_goal`` (m, m/s), and how it
        was found (:class:`LookupInfo`).

        Parameters
        ----------
        X, X_goal : array_like (2,)
            Current apex and goal ``[z (m), ydot (m/s)]``, inside the grid.
        refine : bool
            Next to an infeasible cell, solve the deadbeat on the table's map (with the
            table's limits) instead of interpolating over the feasible cells. Costs one
            deadbeat solve (milliseconds on the AAS, more on the exact map; the first
            call builds the solver).

        Raises
        ------
        ValueError
            ``X`` or ``X_goal`` outside the grid or not finite.
        InfeasibleGoal
            Every surrounding cell is infeasible (without ``refine``), or the refined
            solve finds the goal unreachable; the message states the values with units.
        """
        X = as_vector("X", X, 2, ("z", "ydot"))
        X_goal = as_vector("X_goal", X_goal, 2, ("z", "ydot"))
        idx, wts = self._corners(np.concatenate([X, X_goal]))
        cells, weights, corner_bits = [], [], []
        for bits in itertools.product((0, 1), repeat=4):
            w = 1.0
            cell = []
            for b, i, t, ax in zip(bits, idx, wts, self.axes):
                if len(ax) == 1:
                    if b:
                        w = 0.0
                    cell.append(0)
                    continue
                w *= t if b else 1 - t
                cell.append(i + b)
            if w > 0.0:
                cells.append(tuple(cell))
                weights.append(w)
                corner_bits.append(bits)
        feas = np.array([bool(np.all(np.isfinite(self.u[c]))) for c in cells])
        n_bad = int((~feas).sum())
        where = f"from apex z = {X[0]:.6g} m, ydot = {X[1]:.6g} m/s"  # InfeasibleGoal states the goal
        if n_bad and refine:
            u = self._refine(X, X_goal, where)
            return u, LookupInfo("refined", len(cells), n_bad)
        if n_bad == len(cells):
            reasons = sorted({str(self.reason[c]) for c in cells})
            raise InfeasibleGoal(
                f"every surrounding table cell is infeasible ({where}; {len(cells)} cell(s), reason: "
                f"{'; '.join(reasons)}); try refine=True to solve the deadbeat exactly", X_goal)
        wv = np.array(weights)
        vals = np.array([self.u[c] for c in cells])  # (n, 3)
        if self.rho_lo_eff is not None:
            vals = np.column_stack([vals, [self.rho_lo_eff[c] for c in cells]])
        if n_bad:
            vals = self._fill_corners(vals, feas, np.array(corner_bits, dtype=float), wv)
        acc = wv @ vals[:, :3]
        if self.rho_lo_eff is not None:
            rho0 = self.constants["rho0"]
            all_inject = bool(np.all(vals[feas, 2] >= rho0))
            acc[1] = min(acc[1], rho0)
            acc[2] = rho0 if all_inject else min(float(wv @ vals[:, 3]), rho0)
        return acc, LookupInfo("feasible_corners" if n_bad else "interpolated", len(cells), n_bad)

    @staticmethod
    def _fill_corners(vals: np.ndarray, feas: np.ndarray, bits: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Values of the infeasible corners from an affine least-squares fit over the
        feasible ones (in the corners' 0/1 coordinates), so the multilinear interpolation
        stays first-order accurate; with too few feasible corners for the fit, the
        feasible corners' weights are renormalised instead."""
        active = [a for a in range(bits.shape[1]) if np.ptp(bits[:, a]) > 0]
        A = np.column_stack([np.ones(len(bits)), bits[:, active]])
        out = vals.copy()
        if feas.sum() >= A.shape[1] and np.linalg.matrix_rank(A[feas]) == A.shape[1]:
            coef, *_ = np.linalg.lstsq(A[feas], vals[feas], rcond=None)
            out[~feas] = A[~feas] @ coef
        else:
            wf = np.where(feas, w, 0.0)
            est = (wf @ np.where(feas[:, None], vals, 0.0)) / wf.sum()
            out[~feas] = est  # the feasible corners' weighted mean: renormalised weights
        return out

    @property
    def model(self) -> HopperModel:
        """The :class:`~slipcas.Slip` / :class:`~slipcas.TdSlip` the table was built for
        (the builder's own instance, whose maps are already built, when there is one); an
        attribute, like :attr:`p` and :attr:`map_kind`."""
        built = self.__dict__.get("_model")
        if built is not None:
            return built
        kw: dict[str, Any] = {k: float(self.constants[k]) for k in ("m", "rho0", "g", "m_leg") if k in self.constants}
        if "torque_profile" in self.constants:
            kw["torque_profile"] = str(self.constants["torque_profile"])
        self.__dict__["_model"] = self._model_class()(**kw)
        return self.__dict__["_model"]

    def _refine(self, X, X_goal, where: str) -> np.ndarray:
        db = self.__dict__.get("_deadbeat")
        if db is None:
            lim = {k: v for k, v in dict(self.info.get("limits", {})).items() if v is not None}
            db = Deadbeat(self.model, map=self.map_kind, limits=DeadbeatLimits(**lim),
                          map_options=dict(self.info.get("map_options", {})))
            self.__dict__["_deadbeat"] = db
        try:
            return np.asarray(db(X, X_goal, self.p), dtype=float)
        except InfeasibleGoal as exc:
            raise InfeasibleGoal(f"refined deadbeat solve failed ({where}): {exc.reason}", X_goal,
                                 exc.closest_X, exc.closest_u, exc.error) from None

    def _miss_note(self) -> str:
        miss = self.info.get("exact_miss") or {}
        if self.map_kind != "approx" or miss.get("z_max") is None:
            return ""
        return (f"\nAAS table: on the exact map its controls miss the goal by up to {100 * miss['z_max']:.2g} % "
                f"in z and {100 * miss['ydot_max']:.2g} % in ydot ({miss['points']} cells checked)")

    # ------------------------------------------------------------------ plot
    def __repr__(self) -> str:
        shape = "x".join(str(len(a)) for a in self.axes)
        return (short_repr(self, ["model_name", "map_kind", "p"])[:-1] +
                f", grid={shape}, feasible={int(np.sum(self.feasible))}/{self.feasible.size})")

    def plot(self, target: PlotTarget = None, X: ArrayLike | None = None) -> Any:
        """Heat maps of the controls over the goal grid ``(z*, ydot*)`` for the current
        apex ``X`` nearest to ``X`` (default: the middle of the grid); infeasible goals
        grey (3 panels).

        ``target``: None (a new figure, returned), a file path (.png/.pdf/.svg, written; the
        path returned) or matplotlib axes (drawn into, returned); see
        :func:`slipcas.figures.plot_to`.
        """
        return plot_to(target, lambda axs: self._draw(axs, X), panels=3, figsize=(14, 4.4), dpi=110)

    def _draw(self, axs, X=None) -> None:
        import matplotlib

        iz = len(self.axes[0]) // 2 if X is None else int(np.argmin(abs(self.axes[0] - X[0])))
        iy = len(self.axes[1]) // 2 if X is None else int(np.argmin(abs(self.axes[1] - X[1])))
        zg, yg = self.axes[2], self.axes[3]
        fig = axs[0].figure
        data, names, units = self.model.display_controls([self.u[iz, iy, :, :, j] for j in range(3)])
        cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.8")
        for ax, d, n, un in zip(axs, data, names, units):
            mesh = ax.pcolormesh(yg, zg, np.ma.masked_invalid(d), shading="auto", cmap=cmap)
            ax.set_xlabel("goal speed ydot* [m/s]")
            ax.set_ylabel("goal apex height z* [m]")
            ax.set_title(f"{n} [{un}]")
            ax.plot([self.axes[1][iy]], [self.axes[0][iz]], "r+", ms=12, mew=2, label="current apex")
            fig.colorbar(mesh, ax=ax)
        axs[0].legend(loc="lower right", fontsize=8)
        n_bad = int((~self.feasible[iz, iy]).sum())
        fig.suptitle(
            f"{self.model_name} deadbeat table ({self.map_kind} map): current apex z = {self.axes[0][iz]:.3g} m, "
            f"ydot = {self.axes[1][iy]:.3g} m/s; k = {self.p[0]:.4g} N/m, d = {self.p[1]:.3g} N s/m; "
            f"grey: infeasible ({n_bad} goals)" + self._miss_note()
        )


def _bad_field(source: str, name: str, msg: str) -> TableFileError:
    return TableFileError(f"{source}: field {name!r}: {msg}")


def _parse_meta(path: Path, raw) -> dict:
    """The ``meta`` field of a table file: a JSON object with ``model``, ``constants``, ``map``."""
    try:
        meta = json.loads(str(raw))
    except json.JSONDecodeError as exc:
        raise TableFileError(f"{path}: field 'meta' is not valid JSON: {exc}") from None
    if not isinstance(meta, dict):
        raise TableFileError(f"{path}: field 'meta' must be a JSON object")
    for key in ("model", "constants", "map"):
        if key not in meta:
            raise TableFileError(f"{path}: field 'meta' lacks {key!r}")
    return meta


def _axis(name: str, spec) -> np.ndarray:
    lo, hi, n = spec
    n = int(n)
    lo, hi = float(lo), float(hi)
    if n < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"{name} grid needs finite bounds and at least 1 point, got {spec}")
    if n > 1 and not hi > lo:
        raise ValueError(f"{name} grid needs max > min, got {spec}")
    if name.startswith("z") and lo <= 0:
        raise ValueError(f"{name} grid must be positive (m), got min {lo}")
    return np.linspace(lo, hi, n) if n > 1 else np.array([lo])


_DEADBEATS: dict[bytes, Deadbeat] = {}


def _solve_rows(task) -> dict:
    """Solve one chunk of grid rows ``[z, ydot, z*, ydot*]``: the batched Newton, then (if
    enabled) the fallback on the cells where it failed. ``task`` is ``(db, rows, p,
    chunk)``, where ``db`` is a :class:`Deadbeat` or, on a worker, its recipe ``(model,
    map, limits, fallback, map_options)`` (built once per process)."""
    import pickle

    db, rows, p, chunk = task
    if isinstance(db, tuple):
        key = pickle.dumps(db)
        if key not in _DEADBEATS:
            model, map_kind, limits, fallback, map_options = db
            _DEADBEATS[key] = Deadbeat(model, map=map_kind, limits=limits, fallback=fallback, map_options=map_options)
        db = _DEADBEATS[key]
    m_rows = rows.shape[0]
    u = np.full((m_rows, 3), np.nan)
    Xr = np.full((m_rows, 2), np.nan)
    v = np.full((m_rows, db.n), np.nan)
    res = np.full(m_rows, np.nan)
    method = np.full(m_rows, "newton", dtype=object)
    reason = np.full(m_rows, "", dtype=object)
    pad = np.vstack([rows, np.repeat(rows[-1:], chunk - m_rows, axis=0)])
    batch = db.batch(chunk)
    outs = batch(pad[:, :2].T, pad[:, 2:].T, np.tile(p[:, None], (1, chunk)))
    out = {k: np.asarray(o).reshape(-1, chunk)[:, :m_rows] for k, o in zip(batch.name_out(), outs)}
    v0, vs, us, Xn, err, status = (out[k] for k in ("v0", "v", "u", "X_next", "err", "status"))
    ok = status[0] == 0
    u[ok], Xr[ok], v[ok], res[ok] = us.T[ok], Xn.T[ok], vs.T[ok], err[0][ok]
    for j in np.flatnonzero(~ok):
        why = DeadbeatStatus(int(status[0][j])).name
        X, Xg = rows[j, :2], rows[j, 2:]
        if not db.fallback:
            method[j], reason[j] = "infeasible", f"Newton {why} (fallback off)"
            continue
        try:
            rr = db.fallback_solve(X, Xg, p, v0[:, j], why)
            u[j], Xr[j], v[j], res[j], method[j] = rr.u, rr.X_reached, rr.command, rr.residual, "nlp"
        except InfeasibleGoal as e:
            method[j], reason[j] = "infeasible", e.reason
            if e.closest_X is not None:
                Xr[j], res[j] = e.closest_X, e.error
    return dict(u=u, X=Xr, v=v, res=res, method=method, reason=reason)


def build_table(model: HopperModel, z: ArrayLike | None = None, ydot: ArrayLike | None = None,
                z_goal: ArrayLike | None = None, ydot_goal: ArrayLike | None = None, p: ArrayLike | None = None,
                map: str = "exact", limits: DeadbeatLimits | None = None, fallback: bool = True,
                progress: bool = True, map_options: dict | None = None, executor: Executor | None = None,
                **options: Any) -> DeadbeatTable:
    """Solve the deadbeat control on every cell of a 4-D grid.

    Parameters
    ----------
    model : HopperModel
        :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip`.
    z, ydot, z_goal, ydot_goal : (min, max, count), optional
        Grid of the current apex height (m), speed (m/s) and of the goal's. Defaults:
        ``model.ranges`` (Table 3.1 / 3.3) with 5 points each.
    p : (k, d), optional
        Spring (N/m) and damping (N s/m); default the middle of ``model.ranges``.
    map : {"exact", "approx"}
        The map inverted. Default ``"exact"``: the table is built offline, so its
        controls land on the goal of the exact map at every grid cell. ``"approx"`` (the
        AAS) builds several times faster, but its controls miss the goal on the exact map
        by the AAS error (percent; measured at build time into ``info["exact_miss"]``).
    limits : DeadbeatLimits, optional
        Actuator limits.
    fallback : bool
        Run the Ipopt fallback on cells whose Newton solve fails (slower; records the
        closest reachable apex of infeasible cells).
    progress : bool
        Progress bar on stderr.
    executor : concurrent.futures.Executor, distributed.Client or str, optional
        Solve the chunks of cells there (a process pool, a Dask client's executor; see
        :mod:`slipcas.cluster`); each worker process builds the deadbeat once. Same cells,
        same table.

    Returns
    -------
    DeadbeatTable
        With ``info["exact_miss"]``: the largest relative miss of the goal height and
        speed on the exact map at up to :data:`MISS_CHECK_CELLS` feasible grid cells.
    """
    axes = _grid_axes(model, [z, ydot, z_goal, ydot_goal])
    p = _check_p(model, p)
    if options:
        renamed_argument("build_table", "**options", "map_options")
    map_options = {**(map_options or {}), **options}
    db = Deadbeat(model, map=map, limits=limits, fallback=fallback, map_options=map_options)
    recipe = (model, map, limits, fallback, map_options)  # each worker builds its own Deadbeat from it
    shape = tuple(len(a) for a in axes)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 4)
    t0 = time.perf_counter()
    cells = _solve_grid(db, recipe, grid, p, executor, progress, f"{model.name} table")
    u, method = cells["u"], cells["method"]
    rho_lo_eff = _rho_lo_eff(db, grid, u, cells["v"], p).reshape(shape) if model.has_latch else None
    seconds = time.perf_counter() - t0
    n = grid.shape[0]
    info = dict(cells=n, newton=int((method == "newton").sum()), nlp=int((method == "nlp").sum()),
                infeasible=int((method == "infeasible").sum()), rate_cells_per_s=n / seconds if seconds else 0.0,
                limits={k: getattr(db.limits, k) for k in db.limits.__dataclass_fields__},
                exact_miss=exact_miss(model, grid, u, p))
    if _jsonable(map_options):
        info["map_options"] = dict(map_options)
    table = DeadbeatTable(
        model_name=model.name, constants=_model_constants(model), p=p, map_kind=map,
        axes=axes, u=u.reshape(shape + (3,)), X_reached=cells["X"].reshape(shape + (2,)),
        residual=cells["res"].reshape(shape), method=method.reshape(shape).astype("<U10"),
        reason=cells["reason"].reshape(shape).astype(str), rho_lo_eff=rho_lo_eff, build_seconds=seconds, info=info,
    )
    table.__dict__["_model"] = model  # refine=True reuses its built maps
    if not map_options and fallback:
        table.__dict__["_deadbeat"] = db
    return table


def _grid_axes(model, specs: list) -> list[np.ndarray]:
    """The four axes from ``(min, max, count)`` specs (None: ``model.ranges`` with 5 points)."""
    r = model.ranges
    keys = ("z", "ydot", "z", "ydot")
    return [_axis(n, s if s is not None else (*r[k], 5)) for n, s, k in zip(AXES, specs, keys)]


def _check_p(model, p) -> np.ndarray:
    """``p = [k > 0, d >= 0]`` (default: the middle of ``model.ranges``)."""
    if p is None:
        r = model.ranges
        p = [sum(r["k"]) / 2, sum(r["d"]) / 2]
    p = as_vector("p", p, 2, ("k", "d"))
    check_parameters(p[0], p[1])
    return p


def chunk_size(n: int) -> int:
    """Cells per task of a table of ``n`` cells: about ``n /`` :data:`PROGRESS_CHUNKS`
    (the progress bar advances per task), at least :data:`MIN_CHUNK`, at most
    :data:`_CHUNK` (the batched solve's width)."""
    return max(1, min(_CHUNK, n, max(MIN_CHUNK, -(-n // PROGRESS_CHUNKS))))


def _solve_grid(db: Deadbeat, recipe: tuple, grid: np.ndarray, p: np.ndarray, executor, progress: bool,
                label: str) -> dict:
    """Every cell of ``grid`` (rows ``[z, ydot, z*, ydot*]``) in tasks of :func:`chunk_size`
    rows (here, or on ``executor``), a progress bar advanced as each task finishes: the
    arrays ``u, X, v, res, method, reason`` over the cells."""
    n = grid.shape[0]
    chunk = chunk_size(n)
    db.batch(chunk)  # built (compiled) here first, before any task runs
    starts = range(0, n, chunk)
    tasks = [(db if executor is None else recipe, grid[start:start + chunk], p, chunk) for start in starts]
    with Progress(n, label=label, enabled=progress) as bar:
        outs = run_tasks(_solve_rows, tasks, executor, bar, what="table cells", size=lambda t: len(t[1]))
    return {k: np.concatenate([out[k] for out in outs]) for k in ("u", "X", "v", "res", "method", "reason")}


def _rho_lo_eff(db: Deadbeat, grid: np.ndarray, u: np.ndarray, v: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The effective latch length (m) per cell of a model with a latch: the force-liftoff
    length plus the negative part of the leg command (NaN in infeasible cells)."""
    edge = db.latch_edge()
    ok = np.all(np.isfinite(u), axis=1)
    L = np.full(grid.shape[0], np.nan)
    if ok.any():
        fm = edge.map(int(ok.sum()))
        L[ok] = np.asarray(fm(grid[ok, :2].T, u[ok, 0][None, :], np.tile(p[:, None], (1, int(ok.sum()))))).ravel()
    return L + np.minimum(v[:, 1], 0)


def _jsonable(obj) -> bool:
    try:
        json.dumps(obj)
        return True
    except (TypeError, ValueError):
        return False


def exact_miss(model, grid: np.ndarray, u: np.ndarray, p: np.ndarray, cells: int = MISS_CHECK_CELLS) -> dict:
    """How far table controls miss their goals on the exact map.

    Parameters
    ----------
    model : HopperModel
    grid : array (n, 4)
        Cells ``[z, ydot, z*, ydot*]`` (m, m/s).
    u : array (n, 3)
        Their controls (NaN rows are skipped).
    p : array (2,)
        ``[k, d]`` (N/m, N s/m).
    cells : int
        Number of feasible cells checked, spread evenly over the feasible ones.

    Returns
    -------
    dict
        ``points`` (cells checked), ``z_max``, ``ydot_max`` (largest ``|z_next - z*| / z*``
        and ``|ydot_next - ydot*| / |ydot*|``, fractions; inf when the exact stride fails),
        ``z_median``, ``ydot_median`` and ``map`` = ``"exact"``.
    """
    ok = np.flatnonzero(np.all(np.isfinite(u), axis=1))
    if ok.size == 0:
        return dict(points=0, z_max=None, ydot_max=None, map="exact")
    pick = ok[np.unique(np.linspace(0, ok.size - 1, min(cells, ok.size)).round().astype(int))]
    f = model.exact_map().map(len(pick))
    out = f(X=grid[pick, :2].T, u=u[pick].T, p=np.tile(np.asarray(p, float)[:, None], (1, len(pick))))
    Xn = np.asarray(out["X_next"]).T
    good = np.asarray(out["status"]).ravel() == 0
    rel = np.abs(Xn - grid[pick, 2:]) / np.abs(grid[pick, 2:])
    rel[~good | ~np.all(np.isfinite(Xn), axis=1)] = np.inf
    z_max, y_max = (float(v) for v in rel.max(axis=0))
    z_med, y_med = (float(v) for v in np.median(rel, axis=0))
    return dict(points=int(len(pick)), z_max=z_max, ydot_max=y_max, z_median=z_med, ydot_median=y_med,
                map="exact")


def _model_constants(model) -> dict:
    """The constants a table records of its model: ``m`` (kg), ``rho0`` (m), ``g`` (m/s^2),
    and ``m_leg`` (kg) and ``torque_profile`` where they are not the defaults."""
    out = dict(m=model.m, rho0=model.rho0, g=model.g)
    if model.m_leg:
        out["m_leg"] = model.m_leg
    profile = getattr(model, "torque_profile", "ramp")
    if profile != "ramp":
        out["torque_profile"] = profile
    return out
