"""``slipcas accuracy``: accuracy of the approximate analytic maps against the exact map.

Samples strides over the thesis' Table 3.1 (SLIP) / 3.3 (TD-SLIP) ranges, keeps those
the exact map completes with the next apex inside the same goal ranges (the strides a
deadbeat controller would command), evaluates every AAS variant and prints the median,
95th percentile and maximum relative error of the next apex height ``z`` and speed
``ydot``; optionally plots the errors against touchdown angle and stiffness.
"""
from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Sequence

import numpy as np

from slipcas._lazy import lazy_import
from slipcas.cli._common import CliError, nonneg_int, output_file, positive_int, staged
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.models.registry import model_class, model_names
from slipcas.progress import Progress, ProgressMode

# the layers this command runs, loaded when first used: a bad argument is refused first
_maps_approx_common = lazy_import("slipcas.maps.approx.common")

if TYPE_CHECKING:  # casadi and the maps are imported only once the arguments are checked
    import casadi as ca

_BATCH = 500
#: file types of --out (matplotlib infers the format from the suffix)
PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def sample_candidates(model, n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Random ``(X, u, p)`` (rows, SI) over ``model.ranges`` with controls around
    typical strides: ``theta_td`` in [-0.5, 0] rad; SLIP: one of ``rho_td``/``rho_lo``
    shortened by up to 15 % / 5 % of ``rho0``; TD-SLIP: ``tau0`` in [0, 10] N m and
    ``t_f`` within +-25 % of the half natural period ``pi sqrt(m/k)``."""
    r = model.ranges
    X = np.column_stack([rng.uniform(*r["z"], n), rng.uniform(*r["ydot"], n)])
    p = np.column_stack([rng.uniform(*r["k"], n), rng.uniform(*r["d"], n)])
    th = rng.uniform(-0.5, 0.0, n)
    u = model.sample_typical_controls(th, p, rng)
    return X, u, p


def _eval(f: "ca.Function", X, u, p) -> dict:
    """Evaluate ``f`` on rows through ``Function.map``; return X_next (n,2), valid (n,)."""
    fm = f.map(X.shape[0])
    res = fm(X=X.T, u=u.T, p=p.T)
    return {"X_next": np.asarray(res["X_next"]).T, "valid": np.asarray(res["valid"]).ravel() > 0.5}


def sample_strides(model, n: int, seed: int = 0, progress: ProgressMode = True) -> dict:
    """``n`` strides valid for the exact map, with the next apex inside the goal ranges.

    Returns a dict of arrays ``X, u, p`` (rows) and ``X_exact`` (exact next apex);
    ``progress`` (True, False or "force") draws a bar over the valid strides found.
    """
    if int(n) < 1:
        raise ValueError(f"n (number of strides) must be at least 1, got {n}")
    rng = np.random.default_rng(seed)
    fe = model.exact_map()
    keep = {"X": [], "u": [], "p": [], "X_exact": []}
    got, tried = 0, 0
    with Progress(n, label=f"{model.name}: valid strides", enabled=progress) as bar:
        while got < n:
            got, tried = _sample_batch(model, fe, rng, keep, got, tried, n, bar)
    return {k: np.concatenate(v)[:n] for k, v in keep.items()}


def _sample_batch(model, fe, rng, keep: dict, got: int, tried: int, n: int, bar) -> tuple[int, int]:
    """One batch of candidates: the valid ones appended to ``keep``; ``(got, tried)`` after it."""
    r = model.ranges
    X, u, p = sample_candidates(model, _BATCH, rng)
    res = _eval(fe, X, u, p)
    Xn = res["X_next"]
    ok = res["valid"] & np.all(np.isfinite(Xn), axis=1)
    ok &= (Xn[:, 0] >= r["z"][0]) & (Xn[:, 0] <= r["z"][1])
    ok &= (Xn[:, 1] >= r["ydot"][0]) & (Xn[:, 1] <= r["ydot"][1])
    for key, arr in (("X", X), ("u", u), ("p", p), ("X_exact", Xn)):
        keep[key].append(arr[ok])
    bar.update(min(got + int(ok.sum()), n) - min(got, n))
    got += int(ok.sum())
    tried += _BATCH
    if tried > 200 * max(n, 10):
        raise RuntimeError("could not sample enough valid strides")
    return got, tried


def variant_errors(model, strides: dict, variant: str) -> dict:
    """Relative errors ``|approx - exact|/|exact|`` of next ``z`` and ``ydot``, and the
    fraction of strides where the variant reports invalid."""
    fa = model.approx_map(variant=variant)
    res = _eval(fa, strides["X"], strides["u"], strides["p"])
    rel = np.abs(res["X_next"] - strides["X_exact"]) / np.abs(strides["X_exact"])
    rel[~res["valid"]] = np.nan
    return {"z": rel[:, 0], "ydot": rel[:, 1], "invalid": float(np.mean(~res["valid"]))}


def summarize(err: np.ndarray) -> tuple[float, float, float]:
    """Median, 95th percentile and maximum of the finite entries (as fractions)."""
    e = err[np.isfinite(err)]
    if e.size == 0:
        return (np.nan, np.nan, np.nan)
    return float(np.median(e)), float(np.percentile(e, 95)), float(np.max(e))


def plot(model, strides: dict, errors: dict, path: str, bins: int = 12) -> None:
    """Binned median (solid) and 95th percentile (dashed) of the relative errors
    against touchdown angle and stiffness, one colour per variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharey="row")
    xs = [(np.degrees(strides["u"][:, 0]), "touchdown angle theta_td (deg)"),
          (strides["p"][:, 0], "stiffness k (N/m)")]
    for i, comp in enumerate(("z", "ydot")):
        for j, (x, label) in enumerate(xs):
            ax = axes[i, j]
            edges = np.quantile(x, np.linspace(0, 1, bins + 1))
            mid = 0.5 * (edges[1:] + edges[:-1])
            idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, bins - 1)
            for n, (name, err) in enumerate(errors.items()):
                e = 100 * err[comp]
                med = [np.nanmedian(e[idx == b]) if np.any(idx == b) else np.nan for b in range(bins)]
                p95 = [np.nanpercentile(e[idx == b], 95) if np.any(idx == b) else np.nan
                       for b in range(bins)]
                color = f"C{n}"
                ax.plot(mid, med, "-o", color=color, ms=3, label=f"{name} median")
                ax.plot(mid, p95, "--", color=color, lw=1, label=f"{name} 95%")
            ax.set_yscale("log")
            ax.set_xlabel(label)
            if j == 0:
                ax.set_ylabel(f"relative error of next {comp} (%)")
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 1].legend(fontsize=7, ncol=2)
    fig.suptitle(f"{model.name}: AAS vs exact return map, {strides['X'].shape[0]} strides "
                 f"(binned median and 95th percentile)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(model_name: str, samples: int, variants: Sequence[str] | None, out: str | None,
        seed: int = 0, progress: ProgressMode = True) -> dict:
    """Sample, compare, print a table; return ``{variant: errors}``.

    Raises ``ValueError`` for an unknown model or variant or ``samples < 1`` (before any work).
    """
    VARIANTS = _maps_approx_common.VARIANTS

    cls = model_class(model_name)  # ValueError naming the model
    if int(samples) < 1:
        raise ValueError(f"samples must be at least 1, got {samples}")
    names = list(variants) if variants else list(VARIANTS[model_name])
    for v in names:
        if v not in VARIANTS[model_name]:
            raise ValueError(f"unknown variant {v!r} for {model_name}; known: {', '.join(VARIANTS[model_name])}")
    model = cls()
    strides = sample_strides(model, samples, seed=seed, progress=progress)
    errors = {}
    print(f"\n{model.name}: relative error of the next apex, AAS variant vs exact map "
          f"({samples} strides, seed {seed}), percent")
    print(f"{'variant':<12} {'z median':>9} {'z 95%':>8} {'z max':>8}   "
          f"{'ydot med':>9} {'ydot 95%':>8} {'ydot max':>8}  invalid")
    for v in names:
        errors[v] = variant_errors(model, strides, v)
        zs = summarize(errors[v]["z"])
        ys = summarize(errors[v]["ydot"])
        print(f"{v:<12} {100*zs[0]:9.3f} {100*zs[1]:8.3f} {100*zs[2]:8.3f}   "
              f"{100*ys[0]:9.3f} {100*ys[1]:8.3f} {100*ys[2]:8.3f}  {100*errors[v]['invalid']:5.1f}%")
    for v in names:
        print(f"  {v}: {VARIANTS[model.name][v][1]}")
    if out:
        with staged(out) as (tmp,):  # all or nothing: a full disk leaves no half-written figure
            plot(model, strides, errors, tmp)
        print(f"wrote {out}")
    return errors


def register(subparsers) -> None:
    """Add the ``accuracy`` subcommand."""
    p = subparsers.add_parser(
        "accuracy",
        help="accuracy of the approximate analytic maps (AAS) against the exact map",
        description=(
            "Sample strides over the thesis' Table 3.1 (slip: z* 1.25-1.75 m, ydot* "
            "1.25-2.75 m/s, k 800-2000 N/m, d 3-15 N s/m, m 1 kg, rho0 1 m) or Table 3.3 "
            "(tdslip: z* 0.25-0.35 m, ydot* 1.2-1.8 m/s, k 4200-5400 N/m, d 3-15 N s/m, "
            "m 4 kg, rho0 0.225 m) ranges with touchdown angles in [-0.5, 0] rad and leg "
            "commands (slip: rho_td, rho_lo in m; tdslip: tau0 0-10 N m, t_f in s) whose "
            "exact stride is valid and lands inside the goal ranges; print the median / "
            "95th percentile / max relative error (percent) of the next apex height z (m) "
            "and speed ydot (m/s) for each AAS variant."
        ),
    )
    p.add_argument("--model", choices=model_names(), default="slip")
    p.add_argument("--samples", type=positive_int, default=2000, help="number of valid strides (default 2000)")
    p.add_argument("--variant", action="append", default=None,
                   help="AAS variant (repeatable; default: all of slipcas.maps.approx.common.VARIANTS for the model)")
    p.add_argument("--out", type=output_file(*PLOT_SUFFIXES), default=None, metavar="FILE.png",
                   help="error plot (vs theta_td in deg, k in N/m); .png, .pdf or .svg")
    p.add_argument("--seed", type=nonneg_int, default=0, help="random seed (non-negative integer)")
    add_progress_arguments(p)
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    VARIANTS = _maps_approx_common.VARIANTS

    for v in args.variant or ():
        if v not in VARIANTS[args.model]:
            raise CliError(f"argument --variant: unknown variant {v!r} for {args.model}; "
                           f"choose from {', '.join(VARIANTS[args.model])}")
    run(args.model, args.samples, args.variant, args.out, seed=args.seed, progress=progress_mode(args))
    return 0
