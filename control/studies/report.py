"""Tables and figures of a study (thesis Tables 3.2 / 3.4, Figs. 3.4, 3.8, 3.11, 3.15).

Means and standard deviations are over the runs that reached steady state; runs that
fell, failed in the controller or hit the stride cap are counted by reason and listed
under the table (the thesis excluded its unstable runs without counting them).
"""
from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path
from typing import Sequence

import numpy as np

from slipcas.atomic import replacing
from slipcas.control.studies.engine import CONVERGED
from slipcas.models.registry import model_class

__all__ = ["THESIS", "summarize", "format_table", "plot_study", "write_outputs"]

MEASURES = ("sse_a", "sse_k", "sse_d")
LABELS = {"nonadaptive": "Non-adaptive", "aas": "AAS adaptive", "esm": "ESM adaptive", "exact": "exact adaptive"}
#: the thesis' Tables 3.2 (slip) and 3.4 (tdslip): (mean, std) in percent; None = not given
THESIS: dict[str, dict[str, dict[str, tuple[float, float | None]]]] = {
    "slip": {
        "nonadaptive": {"sse_a": (6.56, 4.64), "sse_k": (10, 6.20), "sse_d": (10, 6.20)},
        "aas": {"sse_a": (0.002, 0.001), "sse_k": (2.34, 1.45), "sse_d": (5.53, 2.81)},
        "esm": {"sse_a": (0.52, 0.45), "sse_k": (0.0008, 0.0005), "sse_d": (0.007, 0.005)},
    },
    "tdslip": {
        "nonadaptive": {"sse_a": (2.47, 0.52), "sse_k": (10, 6.20), "sse_d": (10, 6.20)},
        "aas": {"sse_a": (0.18, 0.12), "sse_k": (3.57, 1.61), "sse_d": (3.89, 1.31)},
        "esm": {"sse_a": (0.95, 0.35), "sse_k": (1.95e-8, None), "sse_d": (2.48e-8, None)},
    },
}


def summarize(rows: dict, configs: Sequence[str]) -> list[dict]:
    """Per configuration: ``runs``, ``converged``, ``reasons`` (Counter of the other
    statuses), ``strides`` (mean over converged) and ``<measure>_mean`` / ``_std`` (%)."""
    out = []
    for c in configs:
        sel = rows["config"] == c
        ok = sel & (rows["status"] == CONVERGED)
        entry = {"config": c, "runs": int(sel.sum()), "converged": int(ok.sum()),
                 "reasons": Counter(s for s in rows["status"][sel] if s != CONVERGED),
                 "strides": float(np.mean(rows["strides"][ok])) if ok.any() else np.nan}
        for m in MEASURES:
            v = rows[m][ok]
            v = v[np.isfinite(v)]
            entry[f"{m}_mean"] = float(np.mean(v)) if len(v) else np.nan
            entry[f"{m}_std"] = float(np.std(v)) if len(v) else np.nan
        out.append(entry)
    return out


def _pm(mean: float, std: float | None) -> str:
    if mean is None or not np.isfinite(mean):
        return "-"
    if std is None:
        return f"{mean:.3g}"
    return f"{mean:.3g} ± {std:.2g}"


def format_table(model: str, table: list[dict], total_runs: int | None = None) -> str:
    """The study's table next to the thesis' (percent), then the runs excluded by reason."""
    ref = THESIS.get(model, {})
    cls = model_class(model)
    name = f"{cls.thesis_table} ({cls.label})" if cls.thesis_table else f"({cls.label or model})"
    head = f"{'configuration':<16}" + "".join(f"{m:>22}{'thesis':>18}" for m in ("SSE_a", "SSE_k", "SSE_d"))
    lines = [f"Steady-state errors (%), mean ± std over converged runs; thesis {name}", head, "-" * len(head)]
    for e in table:
        c = e["config"]
        cells = ""
        for m in MEASURES:
            t = ref.get(c, {}).get(m)
            cells += f"{_pm(e[m + '_mean'], e[m + '_std']):>22}{(_pm(*t) if t else '-'):>18}"
        lines.append(f"{LABELS.get(c, c):<16}{cells}")
    lines.append("")
    lines.append("runs per configuration: converged / total, mean strides to steady state; excluded runs by reason")
    for e in table:
        lines.append(f"  {LABELS.get(e['config'], e['config']):<16} {e['converged']} / {e['runs']}"
                     + (f" of {total_runs}" if total_runs and e["runs"] < total_runs else "")
                     + f", {e['strides']:.1f} strides")
        for reason, n in sorted(e["reasons"].items(), key=lambda kv: -kv[1]):
            lines.append(f"      {n:>8}  {reason}")
    return "\n".join(lines)


def _by_deviation(rows: dict, config: str, measure: str, axis: str):
    ok = (rows["config"] == config) & (rows["status"] == CONVERGED) & np.isfinite(rows[measure])
    devs = np.unique(rows[axis][rows["config"] == config])
    mean = np.array([np.mean(rows[measure][ok & (rows[axis] == v)]) if np.any(ok & (rows[axis] == v)) else np.nan
                     for v in devs])
    std = np.array([np.std(rows[measure][ok & (rows[axis] == v)]) if np.any(ok & (rows[axis] == v)) else np.nan
                    for v in devs])
    return devs, mean, std


def plot_study(out: Path, model: str, rows: dict, configs: Sequence[str]) -> list[Path]:
    """Fig. 3.4 / 3.11 (tracking error against the initial ``k`` and ``d`` deviation) and
    Fig. 3.8 / 3.15 (estimation errors), means with standard-deviation bars, log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = {"nonadaptive": ("k", "o"), "aas": ("tab:blue", "s"), "esm": ("tab:red", "^"),
              "exact": ("tab:green", "d")}
    title = model_class(model).label or model
    paths = []
    specs = [
        ("tracking", [("sse_a", "k_dev", r"$SSE_a$ (%)", r"initial $\hat k_0 / k$"),
                      ("sse_a", "d_dev", r"$SSE_a$ (%)", r"initial $\hat d_0 / d$")], configs),
        ("estimation", [("sse_k", "k_dev", r"$SSE_k$ (%)", r"initial $\hat k_0 / k$"),
                        ("sse_d", "d_dev", r"$SSE_d$ (%)", r"initial $\hat d_0 / d$")],
         [c for c in configs if c != "nonadaptive"]),
    ]
    for name, panels, cfgs in specs:
        if not cfgs:
            continue
        fig, axes = plt.subplots(2, 1, figsize=(6.4, 6.4))
        for ax, (measure, axis, ylabel, xlabel) in zip(axes, panels):
            n = len(cfgs)
            for j, c in enumerate(cfgs):
                devs, mean, std = _by_deviation(rows, c, measure, axis)
                if not np.any(np.isfinite(mean)):
                    continue
                col, mk = styles.get(c, ("gray", "x"))
                x = devs + (j - (n - 1) / 2) * 0.004  # small offsets so the bars do not overlap
                lower = np.minimum(std, mean * 0.999)  # the log axis cannot show mean - std <= 0
                ax.errorbar(x, mean, yerr=[lower, std], color=col, marker=mk, capsize=3, lw=1, label=LABELS[c])
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.grid(True, which="both", alpha=0.3)
        axes[0].legend(fontsize=8)
        what = "apex tracking" if name == "tracking" else "parameter estimation"
        axes[0].set_title(f"{title}: steady-state {what} error (mean ± std over converged runs)", fontsize=9)
        fig.tight_layout()
        path = out / f"fig_{name}.png"
        try:
            with replacing(path) as tmp:
                fig.savefig(tmp, dpi=110)
        finally:
            plt.close(fig)
        paths.append(path)
    return paths


def write_outputs(out: Path, model: str, size, rows: dict, table: list[dict], figures: bool = True,
                  total_runs: int | None = None) -> tuple[str, list[Path]]:
    """Write ``table.txt``, ``table.csv`` and (optionally) the figures; return the table
    text and the figure paths."""
    text = format_table(model, table, total_runs)
    (out / "table.txt").write_text(text + "\n")
    ref = THESIS.get(model, {})
    with open(out / "table.csv", "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["config", "runs", "converged", "strides"]
                   + [f"{m}_{s}" for m in MEASURES for s in ("mean", "std", "thesis_mean", "thesis_std")]
                   + ["excluded"])
        for e in table:
            row = [e["config"], e["runs"], e["converged"], e["strides"]]
            for m in MEASURES:
                t = ref.get(e["config"], {}).get(m, (None, None))
                row += [e[m + "_mean"], e[m + "_std"], "" if t[0] is None else t[0], "" if t[1] is None else t[1]]
            row.append("; ".join(f"{k}: {v}" for k, v in e["reasons"].items()))
            w.writerow(row)
    figs = plot_study(out, model, rows, [e["config"] for e in table]) if figures else []
    return text, figs
