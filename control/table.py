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
"""
from __future__ import annotations

import csv
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from slipcas.control.deadbeat import Deadbeat, DeadbeatLimits, DeadbeatStatus, InfeasibleGoal
from slipcas.model import as_vector
from slipcas.progress import Progress

__all__ = ["DeadbeatTable", "build_table"]

AXES = ("z", "ydot", "z_goal", "ydot_goal")
AXIS_UNITS = ("m", "m/s", "m", "m/s")
_CHUNK = 2000


@dataclass
class DeadbeatTable:
    """A deadbeat control table and its multilinear lookup.

    Call as ``table(X, X_goal) -> u`` (numpy (3,)); raises ``ValueError`` outside the
    grid and :class:`InfeasibleGoal` when a surrounding cell is infeasible.

    Attributes
    ----------
    model_name : str
        ``"slip"`` or ``"tdslip"``.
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

    # ------------------------------------------------------------------ io
    @property
    def control_names(self) -> tuple[str, str, str]:
        return ("theta_td", "rho_td", "rho_lo") if self.model_name == "slip" else ("theta_td", "tau0", "t_f")

    @property
    def control_units(self) -> tuple[str, str, str]:
        return ("rad", "m", "m") if self.model_name == "slip" else ("rad", "N m", "s")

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
        arrays = dict(u=self.u, X_reached=self.X_reached, residual=self.residual,
                      method=self.method.astype(str), reason=self.reason.astype(str), p=self.p,
                      **{f"axis_{a}": ax for a, ax in zip(AXES, self.axes)})
        if self.rho_lo_eff is not None:
            arrays["rho_lo_eff"] = self.rho_lo_eff
        meta = dict(model=self.model_name, constants=self.constants, map=self.map_kind,
                    build_seconds=self.build_seconds, info=self.info)
        np.savez_compressed(npz_path, meta=json.dumps(meta), **arrays)
        return csv_path, npz_path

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
        """Load a table from its ``.npz`` (a ``.csv`` path loads its ``.npz`` sibling)."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            return cls(
                model_name=meta["model"], constants=meta["constants"], p=z["p"], map_kind=meta["map"],
                axes=[z[f"axis_{a}"] for a in AXES], u=z["u"], X_reached=z["X_reached"],
                residual=z["residual"], method=z["method"], reason=z["reason"],
                rho_lo_eff=z["rho_lo_eff"] if "rho_lo_eff" in z.files else None,
                build_seconds=meta.get("build_seconds", 0.0), info=meta.get("info", {}),
            )

    # ------------------------------------------------------------------ lookup
    def _corners(self, q: np.ndarray):
        """Lower indices and weights of point ``q`` (4,) on each axis."""
        idx, wts = [], []
        for a, (name, unit, ax, v) in enumerate(zip(AXES, AXIS_UNITS, self.axes, q)):
            if len(ax) == 1:
                if abs(v - ax[0]) > 1e-12 * max(1.0, abs(ax[0])):
                    raise ValueError(f"{name} = {v} {unit} is off the one-point table axis {ax[0]}")
                idx.append(0)
                wts.append(0.0)
                continue
            if not ax[0] - 1e-12 <= v <= ax[-1] + 1e-12:
                raise ValueError(f"{name} = {v} {unit} is outside the table range [{ax[0]}, {ax[-1]}]")
            i = int(np.clip(np.searchsorted(ax, v, side="right") - 1, 0, len(ax) - 2))
            idx.append(i)
            wts.append(float(np.clip((v - ax[i]) / (ax[i + 1] - ax[i]), 0.0, 1.0)))
        return idx, wts

    def __call__(self, X, X_goal) -> np.ndarray:
        """The interpolated control ``u`` (3,) for apex ``X`` and goal ``X_goal`` (m, m/s)."""
        X = as_vector("X", X, 2, ("z", "ydot"))
        X_goal = as_vector("X_goal", X_goal, 2, ("z", "ydot"))
        idx, wts = self._corners(np.concatenate([X, X_goal]))
        acc = np.zeros(3)
        acc_lo = 0.0
        all_inject = True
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
            if w == 0.0:
                continue
            c = tuple(cell)
            uc = self.u[c]
            if not np.all(np.isfinite(uc)):
                raise InfeasibleGoal(f"table cell {c} is infeasible: {self.reason[c]}", X_goal)
            acc += w * uc
            if self.rho_lo_eff is not None:
                acc_lo += w * self.rho_lo_eff[c]
                all_inject &= bool(uc[2] >= self.constants["rho0"])
        if self.rho_lo_eff is not None:
            rho0 = self.constants["rho0"]
            acc[1] = min(acc[1], rho0)
            acc[2] = rho0 if all_inject else min(acc_lo, rho0)
        return acc

    # ------------------------------------------------------------------ plot
    def plot(self, path: str | Path, X=None):
        """Heat maps of the controls over the goal grid ``(z*, ydot*)`` for the current
        apex ``X`` nearest to ``X`` (default: the middle of the grid); infeasible goals
        grey. Saves a PNG at ``path`` and returns the figure."""
        import matplotlib

        matplotlib.use(matplotlib.get_backend())
        import matplotlib.pyplot as plt

        iz = len(self.axes[0]) // 2 if X is None else int(np.argmin(abs(self.axes[0] - X[0])))
        iy = len(self.axes[1]) // 2 if X is None else int(np.argmin(abs(self.axes[1] - X[1])))
        zg, yg = self.axes[2], self.axes[3]
        fig, axs = plt.subplots(1, 3, figsize=(14, 4.4), constrained_layout=True)
        names = list(self.control_names)
        units = list(self.control_units)
        data = [self.u[iz, iy, :, :, j] for j in range(3)]
        if self.model_name == "slip":  # show the signed leg command: one picture for both branches
            rho0 = self.constants["rho0"]
            data = [data[0], rho0 - data[1], rho0 - data[2]]
            names = ["theta_td", "rho0 - rho_td", "rho0 - rho_lo"]
            units = ["rad", "m", "m"]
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
            f"grey: infeasible ({n_bad} goals)"
        )
        fig.savefig(path, dpi=110)
        return fig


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


def build_table(model, z=None, ydot=None, z_goal=None, ydot_goal=None, p=None, map: str = "approx",
                limits: DeadbeatLimits | None = None, fallback: bool = True, progress: bool = True,
                **map_options) -> DeadbeatTable:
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
    map : {"approx", "exact"}
        The map inverted.
    limits : DeadbeatLimits, optional
        Actuator limits.
    fallback : bool
        Run the Ipopt fallback on cells whose Newton solve fails (slower; records the
        closest reachable apex of infeasible cells).
    progress : bool
        Progress bar on stderr.
    """
    r = model.ranges
    specs = [z, ydot, z_goal, ydot_goal]
    keys = ("z", "ydot", "z", "ydot")
    axes = [_axis(n, s if s is not None else (*r[k], 5)) for n, s, k in zip(AXES, specs, keys)]
    if p is None:
        p = [sum(r["k"]) / 2, sum(r["d"]) / 2]
    p = as_vector("p", p, 2, ("k", "d"))
    if p[0] <= 0:
        raise ValueError(f"p[k] (spring, N/m) must be positive, got {p[0]}")
    if p[1] < 0:
        raise ValueError(f"p[d] (damping, N s/m) must be non-negative, got {p[1]}")
    db = Deadbeat(model, map=map, limits=limits, fallback=fallback, **map_options)
    shape = tuple(len(a) for a in axes)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 4)
    n = grid.shape[0]
    u = np.full((n, 3), np.nan)
    Xr = np.full((n, 2), np.nan)
    v = np.full((n, db.n), np.nan)
    res = np.full(n, np.nan)
    method = np.full(n, "newton", dtype=object)
    reason = np.full(n, "", dtype=object)
    import time

    t0 = time.perf_counter()
    chunk = min(_CHUNK, n)
    batch = db.batch(chunk)
    bad = []
    with Progress(n, label=f"{model.name} table", enabled=progress) as bar:
        for start in range(0, n, chunk):
            rows = grid[start:start + chunk]
            m_rows = rows.shape[0]
            pad = np.vstack([rows, np.repeat(rows[-1:], chunk - m_rows, axis=0)])
            out = batch(pad[:, :2].T, pad[:, 2:].T, np.tile(p[:, None], (1, chunk)))
            out = [np.asarray(o).reshape(-1, chunk)[:, :m_rows] for o in out]
            v0, vs, us, Xn, err, _, _, _, status = out
            sl = slice(start, start + m_rows)
            ok = status[0] == 0
            u[sl][ok] = us.T[ok]
            Xr[sl][ok] = Xn.T[ok]
            v[sl][ok] = vs.T[ok]
            res[sl][ok] = err[0][ok]
            for j in np.flatnonzero(~ok):
                bad.append((start + j, DeadbeatStatus(int(status[0][j])).name, v0[:, j]))
            bar.update(m_rows)
        if bad and fallback:
            bar_fb = Progress(len(bad), label="fallback", enabled=progress)
        for i, why, v0 in bad:
            X, Xg = grid[i, :2], grid[i, 2:]
            if not fallback:
                method[i], reason[i] = "infeasible", f"Newton {why} (fallback off)"
                continue
            try:
                rr = db._fallback(X, Xg, p, v0, why)
                u[i], Xr[i], v[i], res[i], method[i] = rr.u, rr.X_reached, rr.command, rr.residual, "nlp"
            except InfeasibleGoal as e:
                method[i], reason[i] = "infeasible", e.reason
                if e.closest_X is not None:
                    Xr[i], res[i] = e.closest_X, e.error
            bar_fb.update(1)
        if bad and fallback:
            bar_fb.close()
    rho_lo_eff = None
    if model.name == "slip":
        edge = db.latch_edge()
        ok = np.all(np.isfinite(u), axis=1)
        L = np.full(n, np.nan)
        if ok.any():
            fm = edge.map(int(ok.sum()))
            L[ok] = np.asarray(fm(grid[ok, :2].T, u[ok, 0][None, :], np.tile(p[:, None], (1, int(ok.sum()))))).ravel()
        rho_lo_eff = (L + np.minimum(v[:, 1], 0)).reshape(shape)
    seconds = time.perf_counter() - t0
    info = dict(cells=n, newton=int((method == "newton").sum()), nlp=int((method == "nlp").sum()),
                infeasible=int((method == "infeasible").sum()), rate_cells_per_s=n / seconds if seconds else 0.0,
                limits={k: getattr(db.limits, k) for k in db.limits.__dataclass_fields__})
    return DeadbeatTable(
        model_name=model.name, constants=dict(m=model.m, rho0=model.rho0, g=model.g), p=p, map_kind=map,
        axes=axes, u=u.reshape(shape + (3,)), X_reached=Xr.reshape(shape + (2,)), residual=res.reshape(shape),
        method=method.reshape(shape).astype(str), reason=reason.reshape(shape).astype(str),
        rho_lo_eff=rho_lo_eff, build_seconds=seconds, info=info,
    )
