"""Viability kernel of the apex map over a state x action grid (as vibly computes it).

The state is the apex height ``z`` (m) at a fixed mechanical energy ``E`` (J): the forward
speed follows, ``ydot = sqrt(2 (E/m - g z))``. The action is the touchdown angle
``theta_td`` (rad); the other controls are the model's passive ones
(``model.passive_controls``: SLIP ``rho_td = rho_lo = rho0``), or given. With no damping
and passive controls the energy is conserved, so the next apex is again on the state grid's
energy level and the state is one number.

Every cell ``(z_i, theta_j)`` is one stride, evaluated once by the batched (compiled) map.
A cell *fails* when its stride cannot complete (a fall: apex below touchdown height, the
hip reaching the ground, no liftoff, ...) or the next apex has ``ydot <= 0`` (the hopper
stops or runs backward). The kernel is then iterated as vibly does: a state-action pair
stays viable while its next state lands in a bin of the state grid whose enclosing grid
points are both viable states (a next state outside the grid is checked against the
outermost grid point); a state is viable while some action is. The iteration ends when
the set of viable states no longer changes.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from slipcas.analysis.errors import NoViableCell
from slipcas.analysis.io import Result
from slipcas.analysis.plots import plot_viability
from slipcas.arguments import check_parameters
from slipcas.cluster import run_tasks
from slipcas.errors import ArgumentError, Status
from slipcas.figures import PlotTarget, plot_to
from slipcas.maps.return_map import ReturnMap
from slipcas.models.base import as_vector
from slipcas.progress import Progress
from slipcas.vocabulary import renamed_argument

if TYPE_CHECKING:  # (matplotlib is imported only to draw)
    from matplotlib.axes import Axes

def apex_speed(model, z, energy: float) -> np.ndarray:
    """Forward apex speed ``sqrt(2 (E/m - g z))`` (m/s) at height ``z`` (m) and energy
    ``energy`` (J); NaN where the energy does not reach ``z``."""
    z = np.asarray(z, dtype=float)
    ke = 2.0 * (energy / model.m - model.g * z)
    with np.errstate(invalid="ignore"):
        return np.where(ke > 0, np.sqrt(np.where(ke > 0, ke, 1.0)), np.nan)


def _grid(name: str, values, unit: str) -> np.ndarray:
    try:
        g = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be numbers ({unit}), got {values!r}") from None
    if g.ndim != 1 or g.size < 2:
        raise ArgumentError(f"{name} must be a 1-D grid of at least 2 values ({unit}), got shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise ArgumentError(f"{name} must be finite ({unit})")
    if not np.all(np.diff(g) > 0):
        raise ArgumentError(f"{name} must be strictly increasing ({unit})")
    return g


@dataclass
class ViabilityResult(Result):
    """Viability kernel on a grid (SI units).

    Attributes
    ----------
    z_grid : numpy.ndarray (N,)
        Apex heights (m), the states.
    action_grid : numpy.ndarray (M,)
        Touchdown angles (rad), the actions.
    energy : float
        Mechanical energy of every state (J).
    p : numpy.ndarray (2,)
        ``[k, d]`` (N/m, N s/m).
    controls : numpy.ndarray (3,)
        The control template; entry 0 (``theta_td``) is replaced by each action.
    z_next : numpy.ndarray (N, M)
        Next apex height (m) of each cell (NaN where it failed).
    failed : numpy.ndarray (N, M), bool
        The stride fails (fall or ``ydot_next <= 0``).
    viable : numpy.ndarray (N, M), bool
        Viable state-action pairs (the kernel in ``Q``).
    kernel : numpy.ndarray (N,), bool
        Viable states (some action is viable).
    iterations : int
        Sweeps of the kernel iteration.
    energy_drift : float
        Largest ``|E_next - E| / E`` over the cells that did not fail: 0 up to the map's
        accuracy for a conservative stride; a larger value says the state grid (one energy
        level) does not describe the next apexes (damping, actuation).
    seconds : float
        Wall time of the map evaluations (s).
    model : str
        Model name; ``map_kind`` / ``backend`` the map used.
    """

    kind = "viability"

    z_grid: np.ndarray
    action_grid: np.ndarray
    energy: float
    p: np.ndarray
    controls: np.ndarray
    z_next: np.ndarray
    failed: np.ndarray
    viable: np.ndarray
    kernel: np.ndarray
    iterations: int
    seconds: float
    energy_drift: float = 0.0
    model: str = ""
    map_kind: str = "exact"
    backend: str = "c"

    def __post_init__(self):
        for name in ("z_grid", "action_grid", "p", "controls", "z_next"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        for name in ("failed", "viable", "kernel"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=bool))
        self.energy = float(self.energy)
        self.iterations = int(self.iterations)
        self.seconds = float(self.seconds)
        self.energy_drift = float(self.energy_drift)

    @property
    def cells(self) -> int:
        """Number of state-action cells."""
        return int(self.failed.size)

    @property
    def cells_per_second(self) -> float:
        """Map evaluations per second of wall time."""
        return self.cells / self.seconds if self.seconds > 0 else math.inf

    def summary(self) -> str:
        """One line: grid, kernel size, time."""
        zk = self.z_grid[self.kernel]
        span = f"z in [{zk.min():.4g}, {zk.max():.4g}] m" if zk.size else "empty"
        return (f"viability {self.model} E={self.energy:.6g} J: {self.kernel.sum()}/{self.kernel.size} viable "
                f"states ({span}), {self.viable.sum()}/{self.cells} viable cells, {self.failed.sum()} failing; "
                f"energy drift {self.energy_drift:.1e}; {self.cells_per_second:,.0f} cells/s")

    def plot(self, target: PlotTarget = None, *, ax: Axes | None = None) -> Any:
        """The grid as an image: failing, non-viable and viable cells.

        ``target``: None (a new figure, returned), a file path (.png/.pdf/.svg, written; the
        path returned) or matplotlib axes (drawn into, returned); see :func:`slipcas.figures.plot_to`.
        ``ax=`` is the older name of an axes target."""

        return plot_to(ax if target is None else target, lambda a: plot_viability(self, ax=a[0]))


def kernel_iteration(z_grid: np.ndarray, z_next: np.ndarray, failed: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The viable cells and states (vibly's rule, see the module docstring) from each
    cell's next state ``z_next`` (N, M) and failure flags (N, M)."""
    N = z_grid.size
    ok = ~failed & np.isfinite(z_next)
    b = np.digitize(np.where(ok, z_next, z_grid[0]), z_grid)  # next state between b-1 and b
    lo, hi = b - 1, b
    viable = ok.copy()
    kernel = viable.any(axis=1)
    for it in range(1, N * z_next.shape[1] + 2):
        lo_ok = np.where(lo >= 0, kernel[np.clip(lo, 0, N - 1)], True)
        hi_ok = np.where(hi < N, kernel[np.clip(hi, 0, N - 1)], True)
        viable = viable & lo_ok & hi_ok
        new = viable.any(axis=1)
        if np.array_equal(new, kernel):
            return viable, kernel, it
        kernel = new
    return viable, kernel, it  # pragma: no cover - the sets shrink every sweep until fixed


def _batch_cells(task) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One chunk of cells: next apex height, speed and status of the first ``m`` columns."""
    rmap, chunk, threads, X, U, P, m = task
    Xn, _, st = rmap.batch(chunk, threads=threads)(X, U, P)
    return np.asarray(Xn[0, :m]), np.asarray(Xn[1, :m]), np.asarray(st[:m])


def viability(model, z_grid, action_grid, p, energy: float, controls=None, kind: str = "exact",
              compiled: bool | str = True, threads: int = 1, chunk: int = 1000, progress: bool = True,
              require: bool = False, map_options: dict | None = None, executor=None,
              backend: str | None = None) -> ViabilityResult:
    """The viability kernel of the apex map of ``model`` over apex heights ``z_grid`` (m)
    and touchdown angles ``action_grid`` (rad) at energy ``energy`` (J).

    Parameters
    ----------
    model : HopperModel or ReturnMap
        The model (its ``model.map(kind, compiled, **map_options)`` is used), or a map.
    z_grid : array (N,)
        Increasing apex heights (m).
    action_grid : array (M,)
        Increasing touchdown angles ``theta_td`` (rad, negative: toe ahead of the hip).
    p : array (2,)
        ``[k, d]`` (N/m, N s/m); use ``d = 0`` for a conservative stride.
    energy : float
        Mechanical energy ``m g z + m ydot**2/2`` (J) of every state.
    controls : array (3,), optional
        The controls with entry 0 replaced by each action; default
        ``model.passive_controls`` (SLIP: ``[theta, rho0, rho0]``).
    kind : str
        Which map (see :meth:`~slipcas.models.base.HopperModel.map`).
    compiled : {True, False, "auto"}
        How the map runs: compiled C (default), CasADi's virtual machine, or C when a
        compiler is found.
    map_options : dict, optional
        The map's options (e.g. ``{"steps": 6}``).
    threads : int
        Threads of the batched map (compiled).
    chunk : int
        Columns per batched call.
    progress : bool
        A tqdm progress bar over the chunks.
    require : bool
        Raise :class:`NoViableCell` when the kernel is empty.
    backend : {"c", "vm"}, optional
        Deprecated spelling of ``compiled``.
    executor : concurrent.futures.Executor, distributed.Client or str, optional
        Evaluate the chunks there (a process pool, a Dask client's executor; see
        :mod:`slipcas.cluster`); the map is sent as its recipe and rebuilt (from the
        worker's compiled cache) once per worker process. Same cells, same result.

    Raises
    ------
    ArgumentError
        Bad grids (not increasing, fewer than 2 values, NaN), energy, ``p``, controls.
    NoViableCell
        ``require=True`` and no state is viable.
    """
    if backend is not None:
        renamed_argument("viability", "backend", "compiled")
        compiled = {"c": True, "vm": False}.get(backend, backend)
    rmap = model if isinstance(model, ReturnMap) else model.map(kind, compiled=compiled, **(map_options or {}))
    model = rmap.model
    zg = _grid("z_grid", z_grid, "m")
    ag = _grid("action_grid", action_grid, "rad")
    if zg[0] <= 0:
        raise ArgumentError(f"z_grid must be positive apex heights (m), got {zg[0]}")
    if not np.all(np.abs(ag) < math.pi / 2):
        raise ArgumentError("action_grid (touchdown angles) must lie in (-pi/2, pi/2) rad")
    p = as_vector("p", p, 2, ("k", "d"))
    check_parameters(p[0], p[1])
    try:
        energy = float(energy)
    except (TypeError, ValueError):
        raise ArgumentError(f"energy must be a real number (J), got {energy!r}") from None
    if not math.isfinite(energy) or energy <= 0:
        raise ArgumentError(f"energy must be positive and finite (J), got {energy}")
    if controls is None:
        import casadi as ca

        controls = np.asarray(ca.DM(model.passive_controls(0.0, math.pi * math.sqrt(model.m / p[0]))).full()).ravel()
    controls = as_vector("controls", controls, 3, model.control_names)
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ArgumentError(f"chunk must be a positive integer, got {chunk!r}")

    N, M = zg.size, ag.size
    Z, A = np.meshgrid(zg, ag, indexing="ij")
    ydot = apex_speed(model, Z, energy)
    reachable = np.isfinite(ydot)
    z_flat, a_flat, y_flat = Z.ravel(), A.ravel(), np.where(reachable, ydot, 1.0).ravel()
    n = z_flat.size
    chunk = int(chunk) if rmap.compiled is True else int(min(chunk, n))  # one compiled size for every grid
    rmap.batch(chunk, threads=threads)  # built (compiled) here first, before any task runs
    z_next = np.full(n, np.nan)
    y_next = np.full(n, np.nan)
    status = np.zeros(n, dtype=int)
    t0 = time.perf_counter()
    bar = Progress(n, label="viability cells", enabled=progress)
    tasks = []
    for a in range(0, n, chunk):
        b = min(a + chunk, n)
        idx = np.arange(a, b)
        if b - a < chunk:  # pad the last chunk with its last cell
            idx = np.concatenate([idx, np.full(chunk - (b - a), b - 1)])
        X = np.vstack([z_flat[idx], y_flat[idx]])
        U = np.tile(controls[:, None], (1, chunk))
        U[0] = a_flat[idx]
        P = np.tile(p[:, None], (1, chunk))
        tasks.append((rmap, chunk, threads, X, U, P, b - a))
    outs = run_tasks(_batch_cells, tasks, executor, bar, what="viability cells", size=lambda t: t[-1])
    for a, (zn, yn, st) in zip(range(0, n, chunk), outs):
        b = a + zn.size
        z_next[a:b], y_next[a:b], status[a:b] = zn, yn, st
    bar.close()
    seconds = time.perf_counter() - t0
    failed = (status != Status.OK) | ~np.isfinite(z_next) | ~(y_next > 0) | ~reachable.ravel()
    e_next = model.m * (model.g * z_next + 0.5 * y_next**2)
    drift = float(np.max(np.abs(e_next[~failed] - energy)) / energy) if np.any(~failed) else 0.0
    z_next = np.where(failed, np.nan, z_next).reshape(N, M)
    failed = failed.reshape(N, M)
    viable, kernel, iterations = kernel_iteration(zg, z_next, failed)
    res = ViabilityResult(z_grid=zg, action_grid=ag, energy=energy, p=p, controls=controls, z_next=z_next,
                          failed=failed, viable=viable, kernel=kernel, iterations=iterations, seconds=seconds, energy_drift=drift,
                          model=model.name, map_kind=rmap.kind, backend=rmap.backend)
    if require and not kernel.any():
        raise NoViableCell(
            f"no viable cell on the {N} x {M} grid (z in [{zg[0]:.4g}, {zg[-1]:.4g}] m, theta_td in "
            f"[{ag[0]:.4g}, {ag[-1]:.4g}] rad, E={energy:.6g} J): {int(failed.sum())} cells fail and the "
            "others leave the viable set"
        )
    return res
