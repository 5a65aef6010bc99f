"""Robustness of the adaptive controllers on the robot plant: SSE_a, SSE_k, SSE_d and the
stride-to-stride jitter of ``p_hat`` against apex measurement noise and each mismatch.

Every run is one closed loop (:func:`slipcas.control.simulate`) of a study configuration
(``nonadaptive``, ``aas``, ``esm``, ``exact``) with an estimator (``newton``, ``rls``,
``ekf``; ``nonadaptive`` runs once, with ``newton``) against a
:class:`~slipcas.control.plants.RobotPlant` that differs from the nominal (a perfect
sensor, no leg mass, no torque limit, no servo error) along one *axis*:

``noise``
    :class:`~slipcas.control.plants.ApexNoise` of ``level * (5 mm, 0.05 m/s)``;
``encoder``
    the thesis robot's encoders (:class:`~slipcas.control.plants.Encoder`, level 1);
``m_leg``
    a leg mass of ``level * m`` in the plant only (the predictor has none);
``tau_max``
    a hip torque limit of ``level`` N m (only for models with a torque control);
``angle_bias``
    a touchdown-angle servo bias of ``level`` rad.

The goal is the centre of the model's reference ranges, the true parameters the centre of
its parameter ranges, the start estimate 10 % above them. Metrics are averaged over the
second half of the strides: ``sse_a`` from the *true* apex (%), ``sse_k``, ``sse_d`` (%),
``jit_k``, ``jit_d`` (standard deviation of the stride-to-stride change of ``p_hat``,
N/m, N s/m). Results are rows of a CSV (:func:`save`, :func:`load`).
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from slipcas.cluster import run_tasks
from slipcas.control.adaptive.controller import AdaptiveController
from slipcas.control.simulation.loop import simulate
from slipcas.control.simulation.robot import ApexNoise, Encoder, RobotPlant
from slipcas.errors import ArgumentError
from slipcas.models.registry import model_from_name
from slipcas.progress import Progress

__all__ = ["AXES", "SIZES", "RobustnessResult", "run_robustness", "save", "load", "summary", "plot"]

#: axis -> (levels, unit, label)
AXES: dict[str, tuple[tuple[float, ...], str, str]] = {
    "noise": ((0.0, 0.1, 0.3, 1.0), "x (5 mm, 0.05 m/s)", "apex noise"),
    "encoder": ((1.0,), "-", "encoders 1 kHz, 0.2 mm/count, 0.2 mm noise"),
    "m_leg": ((0.0, 0.05, 0.1, 0.15), "x m", "leg mass in the plant only"),
    "tau_max": ((math.inf, 10.0, 7.0, 5.0), "N m", "hip torque limit"),
    "angle_bias": ((0.0, 0.005, 0.01, 0.02), "rad", "touchdown-angle bias"),
}
#: size -> (seeds, strides, configs, estimators, levels per axis: None = all)
SIZES = {
    "tiny": (1, 16, ("aas", "exact"), ("newton", "ekf"), 2),
    "small": (2, 30, ("nonadaptive", "aas", "esm", "exact"), ("newton", "rls", "ekf"), 3),
    "full": (5, 60, ("nonadaptive", "aas", "esm", "exact"), ("newton", "rls", "ekf"), None),
}
COLUMNS = ["axis", "level", "config", "estimator", "seed", "status", "sse_a", "sse_k", "sse_d", "jit_k", "jit_d"]
#: Unit of each column of the CSV (in its header: ``sse_a [%]``); the level's unit depends on
#: the axis and is the column ``level_unit`` beside it (:data:`AXES`).
UNITS = {"sse_a": "%", "sse_k": "%", "sse_d": "%", "jit_k": "N/m", "jit_d": "N s/m"}
#: The CSV header: :data:`COLUMNS` with their units, and ``level_unit`` after ``level``.
HEADER = [f"{c} [{UNITS[c]}]" if c in UNITS else c for c in COLUMNS[:2]] + ["level_unit"] + [
    f"{c} [{UNITS[c]}]" if c in UNITS else c for c in COLUMNS[2:]]


@dataclass
class RobustnessResult:
    """Rows of a robustness study (dicts with :data:`COLUMNS`) and its settings."""

    model: str
    rows: list[dict] = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    def table(self) -> list[dict]:
        """Mean and standard deviation of each metric over seeds, per (axis, level, config,
        estimator); runs that did not finish count in ``failed``."""
        groups: dict[tuple, list[dict]] = {}
        for r in self.rows:
            groups.setdefault((r["axis"], float(r["level"]), r["config"], r["estimator"]), []).append(r)
        out = []
        for (axis, level, config, est), rs in groups.items():
            ok = [r for r in rs if r["status"] == "ok"]
            row = dict(axis=axis, level=level, config=config, estimator=est, runs=len(rs), failed=len(rs) - len(ok))
            for k in ("sse_a", "sse_k", "sse_d", "jit_k", "jit_d"):
                v = np.array([float(r[k]) for r in ok])
                row[k] = float(v.mean()) if v.size else math.nan
                row[k + "_sd"] = float(v.std()) if v.size else math.nan
            out.append(row)
        return out


def _plant_kwargs(axis: str, level: float, model) -> dict:
    kw: dict[str, Any] = dict(sensor=None, tau_max=math.inf)
    if axis == "noise":
        kw["sensor"] = ApexNoise(level * 5e-3, level * 0.05) if level else None
    elif axis == "encoder":
        kw["sensor"] = Encoder()
    elif axis == "m_leg":
        kw["m_leg"] = level * model.m
    elif axis == "tau_max":
        kw["tau_max"] = level
    elif axis == "angle_bias":
        kw["angle_error"] = level
    return kw


def _one(model, axis, level, config, est, seed, strides) -> dict:

    lo = {k: v for k, v in model.ranges.items()}
    goal = np.array([np.mean(lo["z"]), np.mean(lo["ydot"])])
    p_true = np.array([np.mean(lo["k"]), np.mean(lo["d"])])
    ctl = AdaptiveController.from_config(config, model, 1.1 * p_true, estimator=est)
    plant = RobotPlant(model, p_true, seed=seed, **_plant_kwargs(axis, level, model))
    res = simulate(ctl, plant, goal, goals=goal, strides=strides)
    row = dict(axis=axis, level=level, config=config, estimator=est, seed=seed, status=res.status)
    if res.status != "ok":
        row.update({k: math.nan for k in COLUMNS[6:]})
        return row
    h = strides // 2
    Xt = np.array(plant.X_true)[h + 1:]
    ph = res.p_hat[h:]
    row.update(
        sse_a=float(np.mean(100 * np.linalg.norm(Xt - goal, axis=1) / np.linalg.norm(goal))),
        sse_k=float(np.mean(100 * np.abs(ph[:, 0] - p_true[0]) / p_true[0])),
        sse_d=float(np.mean(100 * np.abs(ph[:, 1] - p_true[1]) / p_true[1])),
        jit_k=float(np.std(np.diff(ph[:, 0]))), jit_d=float(np.std(np.diff(ph[:, 1]))))
    return row


def _one_task(task) -> dict:
    return _one(*task)


def run_robustness(model="tdslip", size: str = "tiny", axes: Sequence[str] | None = None,
                   seeds: int | None = None, strides: int | None = None, progress: bool = True,
                   executor=None) -> RobustnessResult:
    """Run the study (see the module docstring).

    Parameters
    ----------
    model : {"slip", "tdslip"} or HopperModel
        The model family of plant and controllers (a name: default constants).
    size : {"tiny", "small", "full"}
        Seeds, strides, configurations, estimators and levels (:data:`SIZES`).
    axes : sequence of str, optional
        Axes of :data:`AXES` to run (default all that apply to the model).
    seeds, strides : int, optional
        Override the size's seeds per point and strides per run.
    progress : bool or "force"
        A progress bar over the runs on stderr when it is a terminal (``"force"``: also when
        piped, one line per redraw; False: none).
    executor : concurrent.futures.Executor, distributed.Client or str, optional
        Run the closed loops there (a process pool, a Dask client's executor; see
        :mod:`slipcas.cluster`); rows come back in the same order, so the result is the
        same as in one process.

    Raises
    ------
    ArgumentError
        An unknown model, size or axis, or seeds/strides below 1 (strides below 4).
    slipcas.cluster.ClusterLost
        The executor failed (scheduler lost, pool died); nothing is kept.
    """
    if size not in SIZES:
        raise ArgumentError(f"size must be one of {list(SIZES)}, got {size!r}")
    m = model_from_name(model) if isinstance(model, str) else model
    model = m.name
    n_seeds, n_strides, configs, estimators, n_levels = SIZES[size]
    n_seeds = n_seeds if seeds is None else int(seeds)
    n_strides = n_strides if strides is None else int(strides)
    if n_seeds < 1 or n_strides < 4:
        raise ArgumentError(f"seeds must be >= 1 and strides >= 4, got {n_seeds}, {n_strides}")
    has_torque = "N m" in m.control_units
    axes = [a for a in AXES if a != "tau_max" or has_torque] if axes is None else list(axes)
    for a in axes:
        if a not in AXES:
            raise ArgumentError(f"unknown axis {a!r}; known: {list(AXES)}")
        if a == "tau_max" and not has_torque:
            raise ArgumentError(f"axis 'tau_max' needs a torque control; {m.label} has none")
    tasks = []
    for a in axes:
        levels = AXES[a][0] if n_levels is None else AXES[a][0][:n_levels]
        for lv in levels:
            for c in configs:
                for e in (("newton",) if c == "nonadaptive" else estimators):
                    for s in range(n_seeds):
                        tasks.append((a, lv, c, e, s))
    result = RobustnessResult(model=model, meta=dict(model=model, size=size, seeds=n_seeds, strides=n_strides,
                                                     axes=axes, configs=list(configs), estimators=list(estimators)))
    with Progress(len(tasks), label=f"robustness {model}", enabled=progress) as bar:
        result.rows = run_tasks(_one_task, [(m, a, lv, c, e, s, n_strides) for a, lv, c, e, s in tasks], executor,
                                bar, what="robustness runs")
    return result


def save(result: RobustnessResult, csv_path: str | Path, json_path: str | Path | None = None) -> None:
    """Write the rows as CSV (header :data:`HEADER`: names with units) and (optionally) the
    settings and the table as JSON."""
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HEADER)
        for r in result.rows:
            w.writerow([r[k] for k in COLUMNS[:2]] + [AXES.get(r["axis"], (None, ""))[1]] + [r[k] for k in COLUMNS[2:]])
    if json_path is not None:
        Path(json_path).write_text(json.dumps(dict(meta=result.meta, table=result.table()), indent=1,
                                              default=float))


def load(csv_path: str | Path, model: str | None = None) -> RobustnessResult:
    """A :class:`RobustnessResult` from a CSV written by :func:`save` (its header with units,
    or the plain names of earlier versions).

    Raises
    ------
    ArgumentError
        The file lacks a column of :data:`COLUMNS`.
    """
    with open(csv_path, newline="") as fh:
        rows = [{_column_name(k): v for k, v in r.items() if k != "level_unit"} for r in csv.DictReader(fh)]
    if rows and set(COLUMNS) - set(rows[0]):
        raise ArgumentError(f"{csv_path}: missing column(s) {sorted(set(COLUMNS) - set(rows[0]))}")
    for r in rows:
        r["level"] = float(r["level"])
        r["seed"] = int(r["seed"])
        for k in COLUMNS[6:]:
            r[k] = float(r[k])
    return RobustnessResult(model=model or "", rows=rows)


def _column_name(header: str) -> str:
    """``"sse_a [%]"`` -> ``"sse_a"`` (a name without a unit stays as it is)."""
    return header.split(" [", 1)[0].strip() if header else header


def summary(result: RobustnessResult) -> str:
    """The table as text: mean +- sd over seeds (percent; jitter N/m, N s/m)."""
    lines = [f"{'axis':10s} {'level':>7s} {'config':11s} {'est':6s} {'SSE_a %':>17s} {'SSE_k %':>17s} "
             f"{'SSE_d %':>17s} {'jit k':>8s} {'jit d':>8s} fail"]
    for r in result.table():
        def pm(k):
            return f"{r[k]:8.3g} +- {r[k + '_sd']:<5.2g}"
        lines.append(f"{r['axis']:10s} {r['level']:7.3g} {r['config']:11s} {r['estimator']:6s} {pm('sse_a')} "
                     f"{pm('sse_k')} {pm('sse_d')} {r['jit_k']:8.3g} {r['jit_d']:8.3g} {r['failed']}")
    return "\n".join(lines)


def plot(result: RobustnessResult, path: str | Path) -> None:
    """One row of panels per axis (SSE_a, SSE_k, SSE_d against the level, log y axes), one
    line per configuration and estimator; written to ``path``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    tab = result.table()
    axes = list(dict.fromkeys(r["axis"] for r in tab))
    fig, ax = plt.subplots(len(axes), 3, figsize=(12, 2.8 * len(axes)), squeeze=False)
    for i, a in enumerate(axes):
        rows = [r for r in tab if r["axis"] == a]
        for key in dict.fromkeys((r["config"], r["estimator"]) for r in rows):
            rs = sorted((r for r in rows if (r["config"], r["estimator"]) == key), key=lambda r: r["level"])
            lv = np.array([r["level"] for r in rs])
            x = np.where(np.isfinite(lv), lv, np.nan)
            if a == "tau_max":  # inf (no limit) drawn at the right
                x = np.where(np.isfinite(lv), lv, 2 * np.nanmax(np.where(np.isfinite(lv), lv, np.nan)))
            for j, m in enumerate(("sse_a", "sse_k", "sse_d")):
                y = np.maximum([r[m] for r in rs], 1e-6)
                ax[i, j].plot(x, y, "o-", ms=3, label=f"{key[0]}/{key[1]}")
        for j, m in enumerate(("SSE_a (%)", "SSE_k (%)", "SSE_d (%)")):
            ax[i, j].set_yscale("log")
            ax[i, j].set_xlabel(f"{AXES[a][2]} [{AXES[a][1]}]")
            ax[i, j].set_ylabel(m)
            ax[i, j].grid(True, which="both", alpha=0.3)
    ax[0, 0].legend(fontsize=7)
    fig.suptitle(f"Robustness on the robot plant ({result.model})")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
