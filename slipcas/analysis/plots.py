"""Figures of the gait analysis, every axis with its unit."""
from __future__ import annotations

import numpy as np


def _axes(ax, figsize=(6.0, 4.5)):
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=figsize, constrained_layout=True)
    return ax


def plot_multipliers(multipliers, ax=None, title: str = "", colors=None, labels=None):
    """Multipliers (a list of arrays of complex numbers) in the complex plane, with the unit
    circle (``abs(multiplier) = 1``, the stability boundary)."""
    ax = _axes(ax, (4.8, 4.5))
    t = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(t), np.sin(t), color="0.5", lw=1, label="unit circle |λ| = 1")
    for i, lam in enumerate(multipliers):
        lam = np.asarray(lam, dtype=complex)
        ax.plot(lam.real, lam.imag, "o", ms=6, label=None if labels is None else labels[i],
                color=None if colors is None else colors[i])
    ax.axhline(0, color="0.85", lw=0.8)
    ax.axvline(0, color="0.85", lw=0.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("Re λ (dimensionless)")
    ax.set_ylabel("Im λ (dimensionless)")
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="best")
    return ax


def plot_continuation(res, axes=None):
    """A continuation: the gait's apex and its multipliers' moduli against the parameter,
    with the unit level marked and folds / flips flagged; plus the multipliers in the
    complex plane with the unit circle."""
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(13.0, 4.0), constrained_layout=True)
    a0, a1, a2 = axes
    x = res.values
    a0.plot(x, res.X[:, 0], "-", label="z (m)")
    a0.plot(x, res.X[:, 1], "-", label="ydot (m/s)")
    a0.set_xlabel(f"{res.parameter} ({res.unit})")
    a0.set_ylabel("apex of the gait: z (m), ydot (m/s)")
    a0.legend(fontsize=8)
    mod = np.abs(res.multipliers)
    for j in range(mod.shape[1]):
        a1.plot(x, mod[:, j], ".-", label=f"|λ{j + 1}|")
    a1.axhline(1.0, color="k", lw=1, ls="--", label="|λ| = 1 (stability boundary)")
    for name, flags, mk in (("fold (λ = +1)", res.fold, "v"), ("flip (λ = -1)", res.flip, "^")):
        if np.any(flags):
            a1.plot(x[flags], np.ones(int(np.sum(flags))), mk, ms=9, color="r", label=name)
    a1.set_xlabel(f"{res.parameter} ({res.unit})")
    a1.set_ylabel("|multiplier| (dimensionless)")
    a1.legend(fontsize=8)
    lam = res.multipliers[np.all(np.isfinite(res.multipliers), axis=1)]
    t = np.linspace(0, 2 * np.pi, 361)
    a2.plot(np.cos(t), np.sin(t), color="0.5", lw=1, label="unit circle")
    ok = np.all(np.isfinite(res.multipliers), axis=1)
    for j in range(lam.shape[1]):
        sc = a2.scatter(lam[:, j].real, lam[:, j].imag, c=x[ok], s=14, cmap="viridis")
    a2.set_aspect("equal", adjustable="datalim")
    a2.set_xlabel("Re λ (dimensionless)")
    a2.set_ylabel("Im λ (dimensionless)")
    a2.figure.colorbar(sc, ax=a2, label=f"{res.parameter} ({res.unit})")
    a2.legend(fontsize=8, loc="lower left")
    return axes


def plot_viability(res, ax=None):
    """The viability grid as an image over touchdown angle (deg) and apex height (m):
    failing cells, cells that do not fail but leave the viable set, viable cells; the
    viable states marked beside."""
    from matplotlib.colors import ListedColormap

    ax = _axes(ax, (6.4, 4.8))
    img = np.where(res.failed, 0, np.where(res.viable, 2, 1))
    th = np.asarray(res.action_grid, dtype=float)  # rad, like every input of the package
    cmap = ListedColormap(["#d9d9d9", "#fdae6b", "#3182bd"])
    ax.pcolormesh(th, res.z_grid, img, cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest")
    kz = res.z_grid[res.kernel]
    span = th[-1] - th[0] if th.size > 1 else 1.0
    if kz.size:  # the viable states: a bar right of the grid
        dz = float(np.median(np.diff(res.z_grid))) if res.z_grid.size > 1 else 0.01
        x0 = th[-1] + 0.03 * span
        for z in kz:
            ax.add_patch(__import__("matplotlib.patches", fromlist=["Rectangle"]).Rectangle(
                (x0, z - dz / 2), 0.04 * span, dz, color="k", lw=0, clip_on=False))
        ax.text(x0 + 0.02 * span, res.z_grid[-1], "viable\nstates", fontsize=7, ha="center", va="bottom",
                clip_on=False)
    import matplotlib.patches as mpatches

    ax.legend(handles=[mpatches.Patch(color=c, label=l) for c, l in
                       zip(cmap.colors, ["fails (fall or ydot ≤ 0)", "not viable", "viable"])],
              fontsize=8, loc="upper left")
    ax.set_xlabel("touchdown angle θ_td (rad; negative: toe ahead of the hip)")
    ax.set_ylabel("apex height z (m)")
    ax.set_title(f"viability kernel, {res.model} at E = {res.energy:.6g} J, k = {res.p[0]:g} N/m, "
                 f"d = {res.p[1]:g} N s/m", fontsize=9)
    return ax


def _strides_colorbar(ax, mesh, data) -> None:
    """A colour bar of stride counts: whole strides, each count a band of its own."""
    from matplotlib.ticker import MaxNLocator

    finite = data[np.isfinite(data)]
    if finite.size:
        mesh.set_clim(float(finite.min()) - 0.5, float(finite.max()) + 0.5)
    ax.figure.colorbar(mesh, ax=ax, label="strides to converge (grey: never)", ticks=MaxNLocator(integer=True, min_n_ticks=1))


def plot_basin(res, ax=None):
    """The basin as an image over the initial apex grid: strides to converge (colour),
    never converged (grey)."""
    ax = _axes(ax, (6.4, 4.8))
    data = np.where(res.converged, res.strides_to_converge.astype(float), np.nan)
    cmap = __import__("matplotlib").colormaps["viridis"].copy()
    cmap.set_bad("#d9d9d9")
    m = ax.pcolormesh(res.ydot_grid, res.z_grid, np.ma.masked_invalid(data), cmap=cmap, shading="nearest")

    _strides_colorbar(ax, m, data)
    ax.plot([res.X_goal[1]], [res.X_goal[0]], "r*", ms=12, label="goal")
    ax.set_xlabel("initial forward speed ydot (m/s)")
    ax.set_ylabel("initial apex height z (m)")
    ax.set_title(f"basin of {res.controller}\nwith k_hat/k = {res.p_hat_ratio[0]:g}, d_hat/d = {res.p_hat_ratio[1]:g}",
                 fontsize=9)
    ax.legend(fontsize=8)
    return ax


def plot_parameter_basin(res, ax=None):
    """A parameter basin as an image over the initial estimate errors ``d_hat/d`` and
    ``k_hat/k``: strides to converge (colour), never converged (grey)."""

    ax = _axes(ax, (6.4, 4.8))
    data = np.where(res.converged, res.strides_to_converge.astype(float), np.nan)
    cmap = __import__("matplotlib").colormaps["viridis"].copy()
    cmap.set_bad("#d9d9d9")
    m = ax.pcolormesh(res.d_ratio_grid, res.k_ratio_grid, np.ma.masked_invalid(data), cmap=cmap, shading="nearest")
    _strides_colorbar(ax, m, data)
    ax.plot([1.0], [1.0], "r*", ms=12, label="no error")
    ax.set_xlabel("initial estimate d_hat / d (dimensionless)")
    ax.set_ylabel("initial estimate k_hat / k (dimensionless)")
    ax.set_title(f"parameter basin of {res.controller}\nfrom z = {res.X0[0]:.3g} m, ydot = {res.X0[1]:.3g} m/s "
                 f"to z = {res.X_goal[0]:.3g} m, ydot = {res.X_goal[1]:.3g} m/s", fontsize=9)
    ax.legend(fontsize=8)
    return ax
