"""Draw the figures of the conventions page (run at every docs build by docs/_ext/slipcas_docs.py).

    MPLBACKEND=Agg python docs/figures/make_figures.py [OUT_DIR]

Writes ``geometry.png`` (state, leg angle and torque signs), ``stride.png`` (one TD-SLIP
stride, apex to apex, from the scipy reference integration), ``torque_ramp.png``
(the TD-SLIP hip-torque ramp against time from touchdown) and ``architecture.png`` (the
layers of the package, for the design page) and ``identification_overview.png`` (the
whole-log overview of the shipped raw logger file ``raw_encoder_counts.csv``, segmented
and fitted as on the identification page), and the gait-analysis figures
``analysis_*.png`` (from the results in ``data/``, see ``analysis_results.py``). The stride is computed, not
sketched: ``slipcas.maps.reference.reference_stride`` integrates the Cartesian equations with
scipy, independently of the CasADi maps.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Arc, FancyArrowPatch  # noqa: E402

#: the stride drawn: the thesis robot (TD-SLIP, m = 4 kg, rho0 = 0.225 m)
X0 = (0.30, 1.5)  # apex [z (m), ydot (m/s)]
U = (-0.30, 3.0, 0.06)  # [theta_td (rad), tau0 (N m), t_f (s)]
P = (4800.0, 9.0)  # [k (N/m), d (N s/m)]

LEG = "#1f4e9a"
TORQUE = "#c0392b"
GREY = "0.45"


def _arrow(ax, start, end, color, text=None, text_xy=None, lw=1.8, style="-|>", **kw):
    ax.add_patch(FancyArrowPatch(start, end, arrowstyle=style, mutation_scale=14, color=color, lw=lw, **kw))
    if text:
        ax.annotate(text, text_xy or end, color=color, fontsize=11, ha="center", va="center")


def geometry(out: Path) -> None:
    """Leg angle and torque signs at touchdown and at liftoff."""
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.6))
    rho = 1.0
    for ax, theta, name in ((axes[0], -0.45, "touchdown: $\\theta_{td} < 0$"),
                            (axes[1], 0.45, "liftoff: $\\theta_{lo} > 0$")):
        toe = np.array([0.0, 0.0])
        hip = toe + rho * np.array([math.sin(theta), math.cos(theta)])
        ax.axhline(0, color="k", lw=1.2)
        ax.fill_between([-1.0, 1.0], -0.08, 0, color="0.85")
        ax.plot([0, 0], [0, 1.0], color=GREY, ls="--", lw=1)  # the vertical
        ax.text(0.02 if theta < 0 else -0.02, 0.42, "vertical", color=GREY, fontsize=9,
                ha="left" if theta < 0 else "right")
        ax.plot(*zip(toe, hip), color=LEG, lw=3)
        ax.plot(*hip, "o", color="k", ms=13)
        ax.plot(*toe, "^", color=LEG, ms=9)
        ax.annotate("toe $(y_{toe}, 0)$", toe, (0.12, -0.045), fontsize=9, va="center")
        ax.annotate("hip $(y_{toe} + \\rho\\sin\\theta,\\ \\rho\\cos\\theta)$", hip,
                    (-0.9, 1.3), fontsize=9, arrowprops=dict(arrowstyle="-", color="0.55", lw=0.8,
                                                             shrinkB=8))
        # the angle, from the vertical to the leg
        t1, t2 = sorted([90.0, 90.0 - math.degrees(theta)])
        ax.add_patch(Arc((0, 0), 0.7, 0.7, theta1=t1, theta2=t2, color=LEG, lw=1.5))
        mid = math.radians(90.0 - math.degrees(theta) / 2)
        ax.text(0.45 * math.cos(mid), 0.45 * math.sin(mid), "$\\theta$", color=LEG, fontsize=13,
                ha="center", va="center")
        ax.text(0.5 * hip[0] + (0.07 if theta > 0 else -0.1), 0.5 * hip[1], "$\\rho$", color=LEG, fontsize=13)
        # direction of increasing theta (= positive tau) at the hip: e_theta = (cos, -sin)
        e_th = np.array([math.cos(theta), -math.sin(theta)])
        _arrow(ax, hip, hip + 0.38 * e_th, TORQUE)
        if theta < 0:
            ax.text(*(hip + 0.38 * e_th + np.array([0.0, 0.08])), "$+\\theta$, $+\\tau$", color=TORQUE,
                    fontsize=11, ha="center", va="center")
        else:
            ax.text(*(hip + 0.42 * e_th), "  $+\\theta$, $+\\tau$", color=TORQUE, fontsize=11, ha="left",
                    va="center")
        # the body's velocity (down and forward at touchdown, up and forward at liftoff)
        v_start = hip + np.array([0.12, -0.14 if theta < 0 else 0.1])
        v_end = v_start + np.array([0.3, -0.16 if theta < 0 else 0.16])
        _arrow(ax, v_start, v_end, "k", lw=1.2)
        ax.text(*(v_end + np.array([0.03, 0.0])), "$v$", fontsize=11, va="center")
        ax.set_title(name, fontsize=11)
        ax.set_xlim(-0.95, 1.0)
        ax.set_ylim(-0.1, 1.4)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        for s in ax.spines.values():
            s.set_visible(False)
    _arrow(axes[0], (-0.9, 0.3), (-0.5, 0.3), "k", lw=1.2)
    axes[0].text(-0.9, 0.2, "travel: $+y$, $\\dot y > 0$", fontsize=9)
    fig.suptitle("Leg angle $\\theta$ from the vertical, positive with the hip ahead of the toe; "
                 "$\\theta$ grows in stance", fontsize=11)
    fig.tight_layout()
    fig.savefig(out / "geometry.png", dpi=110)
    plt.close(fig)


def _stride():
    import slipcas
    from slipcas.maps.reference import reference_stride

    model = slipcas.TdSlip()
    ref = reference_stride(model, X0, U, P, dense=True)
    return model, ref


def stride(out: Path, model, ref) -> None:
    """One stride, apex to apex: flight, touchdown, stance, liftoff, flight."""
    g, (z0, yd0), theta_td = model.g, X0, U[0]
    t_td = ref.t_td
    tf = np.linspace(0, t_td, 40)
    y_toe = yd0 * t_td - model.rho0 * math.sin(theta_td)  # apex at y = 0
    fy, fz = yd0 * tf, z0 - 0.5 * g * tf**2
    st = ref.stance
    sy, sz = y_toe + st["y"], st["z"]
    y_lo, z_lo, ydot_lo, zdot_lo = sy[-1], sz[-1], st["ydot"][-1], st["zdot"][-1]
    t2 = np.linspace(0, zdot_lo / g, 40)
    gy, gz = y_lo + ydot_lo * t2, z_lo + zdot_lo * t2 - 0.5 * g * t2**2

    fig, ax = plt.subplots(figsize=(8.0, 4.6))
    ax.axhline(0, color="k", lw=1)
    ax.plot(fy, fz, color="k", lw=1.5, label="flight (ballistic)")
    ax.plot(sy, sz, color=LEG, lw=2.2, label="stance")
    ax.plot(gy, gz, color="k", lw=1.5)
    i_b = int(np.argmin(np.abs(st["t"] - ref.t_b)))
    for i, lab, dx, ha in ((0, "touchdown", -0.012, "right"), (i_b, "bottom", 0.0, "center"),
                           (len(sy) - 1, "liftoff", 0.012, "left")):
        ax.plot([y_toe, sy[i]], [0, sz[i]], color=LEG, lw=1.3, alpha=0.8)
        ax.plot(sy[i], sz[i], "o", color="k", ms=6)
        ax.annotate(lab, (sy[i], sz[i]), (sy[i] + dx, sz[i] + (0.012 if ha != "center" else -0.03)),
                    fontsize=9, ha=ha)
    ax.plot(y_toe, 0, "^", color=LEG, ms=8)
    for y, z, yd, name in ((0.0, z0, yd0, "X_n"), (gy[-1], gz[-1], ydot_lo, "X_{n+1}")):
        ax.plot(y, z, "s", color=TORQUE, ms=7)
        ax.annotate(f"apex ${name} = [z, \\dot y]$\n= [{z:.3f} m, {yd:.3f} m/s]", (y, z), (y, z + 0.025),
                    fontsize=9, ha="center", color=TORQUE)
        ax.plot([y, y], [0, z], color=TORQUE, ls=":", lw=1)
    ax.text(0.01, 0.5 * z0, "$z$", color=TORQUE, fontsize=12)
    ax.set_xlabel("y (m), direction of travel")
    ax.set_ylabel("hip height z (m)")
    ax.set_ylim(-0.02, max(z0, gz[-1]) + 0.1)
    ax.set_xlim(-0.08, gy[-1] + 0.08)
    ax.set_aspect("equal")
    ax.legend(loc="upper center", fontsize=9, frameon=False)
    ax.set_title(f"One TD-SLIP stride, scipy reference: m = {model.m:g} kg, rho0 = {model.rho0:g} m,\n"
                 f"k = {P[0]:g} N/m, d = {P[1]:g} N s/m, u = [{U[0]} rad, {U[1]} N m, {U[2]} s]", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "stride.png", dpi=110)
    plt.close(fig)


def torque_ramp(out: Path, model, ref) -> None:
    """tau(t) = tau0 (1 - t/t_f) on 0 <= t <= t_f from touchdown, then 0; and theta(t)."""
    tau0, t_f = U[1], U[2]
    t_lo = ref.t_lo
    t = np.linspace(-0.02, max(t_lo, t_f) + 0.03, 600)
    tau = np.where((t >= 0) & (t <= t_f), tau0 * (1 - t / t_f), 0.0)
    st = ref.stance
    theta = np.arctan2(st["y"], st["z"])

    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8.4, 5.0), sharex=True, height_ratios=[3, 2])
    ax.plot(t, tau, color=TORQUE, lw=2)
    ax.axvline(0, color="k", lw=1)
    ax.axvline(t_f, color=TORQUE, ls="--", lw=1)
    ax.axvline(t_lo, color=LEG, ls="--", lw=1)
    ax.annotate("$\\tau_0$", (0, tau0), (0.006, tau0 * 1.02), color=TORQUE, fontsize=12)
    ax.text(0.002, -0.55, "touchdown\n$t = 0$", fontsize=9, va="top")
    ax.text(t_f + 0.002, 0.55 * tau0, "$t = t_f$: ramp ends", color=TORQUE, fontsize=9)
    ax.text(t_lo + 0.002, 0.85 * tau0, f"liftoff\n$t_{{lo}}$ = {t_lo:.3f} s", color=LEG, fontsize=9)
    ax.set_ylabel("hip torque $\\tau$ (N m)")
    ax.set_ylim(-1.4, tau0 * 1.25)
    ax.set_title("TD-SLIP hip torque: $\\tau(t) = \\tau_0 (1 - t/t_f)$ for $0 \\leq t \\leq t_f$ "
                 f"(t from touchdown), else 0; here $\\tau_0$ = {tau0} N m, $t_f$ = {t_f} s", fontsize=10)
    ax.grid(alpha=0.3)
    ax2.plot(st["t"], theta, color=LEG, lw=2)
    ax2.axhline(0, color=GREY, lw=0.8)
    ax2.axvline(0, color="k", lw=1)
    ax2.axvline(t_f, color=TORQUE, ls="--", lw=1)
    ax2.axvline(t_lo, color=LEG, ls="--", lw=1)
    ax2.set_ylabel("leg angle $\\theta$ (rad)")
    ax2.set_xlabel("time from touchdown t (s)")
    ax2.text(0.004, theta[0] + 0.08, f"$\\theta_{{td}}$ = {U[0]} rad", fontsize=9)
    ax2.text(st["t"][-1] + 0.002, theta[-1] - 0.15, f"$\\theta_{{lo}}$ = {theta[-1]:.3f} rad", fontsize=9,
             ha="left")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "torque_ramp.png", dpi=110)
    plt.close(fig)


def architecture(out: Path) -> None:
    """The layers as the code has them: :data:`slipcas._layout.LAYERS` bottom up, each
    package a box naming its modules, each line an import at module level from a package to
    one in a lower layer (read from the source by :func:`slipcas._layout.import_graph`)."""
    from slipcas import _layout

    mods = _layout.modules()  # the installed package, wherever the docs are built from
    edges = _layout.import_graph()
    fig, ax = plt.subplots(figsize=(11.5, 7.2))
    h, gap, width = 1.0, 0.55, 12.0
    boxes: dict[str, tuple[float, float, float]] = {}  # package -> (x, y, w)
    colours = ["#eeeeee", "#fbe8c8", "#d5efd5", "#dbe9f6", "#f6d5d5", "#f6e3d5", "#e3dcf2", "#dde8e0"]
    for i, (layer, packages) in enumerate(_layout.LAYERS):
        y = i * (h + gap)
        shown = [p for p in packages if any(_layout.package_of(m) == p for m in mods)]
        if layer == "foundation":
            shown = [" ".join(p.split(".")[-1] for p in shown)]
        w = width / len(shown)
        ax.text(-0.1, y + h / 2, layer, fontsize=9, fontweight="bold", ha="right", va="center")
        for j, p in enumerate(shown):
            x = j * w
            ax.add_patch(plt.Rectangle((x + 0.05, y), w - 0.1, h, facecolor=colours[i % len(colours)],
                                       edgecolor="0.35", lw=1.0))
            if layer == "foundation":
                ax.text(x + w / 2, y + h / 2, "slipcas: " + p, fontsize=7.5, ha="center", va="center")
                for q in packages:
                    boxes[q] = (x, y, w)
                continue
            boxes[p] = (x, y, w)
            names = sorted({m.split(".")[-1] for m in mods if _layout.package_of(m) == p
                            and m != p and not m.split(".")[-1].startswith("_")})
            if not names:
                names = [{"slipcas": "(public names, imported on first use)",
                          "slipcas.control": "(public names)", "slipcas.__main__": "(python -m slipcas)"}
                         .get(p, "(one module)")]
            lines, line = [], ""
            for n in names:
                if len(line) + len(n) > max(12, int(w * 10)):
                    lines.append(line.rstrip())
                    line = ""
                line += n + " "
            lines.append(line.rstrip())
            ax.text(x + w / 2, y + h - 0.08, p.removeprefix("slipcas."), fontsize=8, fontweight="bold",
                    ha="center", va="top")
            ax.text(x + w / 2, y + h - 0.34, "\n".join(lines[:4]), fontsize=5.2, ha="center", va="top",
                    family="monospace", color="0.25")
    for (src, dst), n in edges.items():
        if src not in boxes or dst not in boxes or boxes[src][1] == boxes[dst][1] \
                or _layout.layer_of(dst) == "foundation":  # every layer uses the foundation
            continue
        (xs, ys, ws), (xd, yd, wd) = boxes[src], boxes[dst]
        ax.annotate("", xy=(xd + wd / 2, yd + h), xytext=(xs + ws / 2, ys),
                    arrowprops=dict(arrowstyle="-|>", color="0.4", lw=0.4 + 0.15 * min(n, 8), alpha=0.45,
                                    shrinkA=0, shrinkB=0))
    ax.set_xlim(-2.6, width + 0.1)
    ax.set_ylim(-0.2, len(_layout.LAYERS) * (h + gap))
    ax.axis("off")
    ax.set_title("slipcas as the code has it: layers bottom up, a box per package, an arrow where a package "
                 "imports another\n(width: number of imports; every layer also uses the foundation; drawn "
                 "from the source by slipcas._layout, which tests/test_layout.py checks)", fontsize=9.5)
    fig.tight_layout()
    fig.savefig(out / "architecture.png", dpi=130)
    plt.close(fig)


def identification_overview(out: Path) -> None:
    """The overview plot of the raw encoder-count log, read, segmented and fitted as the
    identification page shows (``slipcas identify ... --plot`` writes the same figure)."""
    from slipcas.identification import (
        EXAMPLE_M_LEG,
        EXAMPLE_READ_OPTIONS,
        EXAMPLE_RHO0,
        example_logs,
        identify,
        read_hop_log,
        segment,
    )
    from slipcas.identification.plotting import plot_overview

    raw = next(p for p in example_logs("raw") if p.name == "raw_encoder_counts.csv")
    log = read_hop_log(raw, **EXAMPLE_READ_OPTIONS[raw.name])
    seg = segment(log, rho0=EXAMPLE_RHO0)
    res = identify(log, rho0=EXAMPLE_RHO0, m_leg=EXAMPLE_M_LEG)
    plot_overview(seg, str(out / "identification_overview.png"), theta=res.theta,
                  m_leg=EXAMPLE_M_LEG, g=res.g)
    plt.close("all")


def analysis_figures(out: Path) -> None:
    """The gait-analysis page's figures, drawn from the results saved in ``data/`` by
    ``analysis_results.py`` (reloaded with ``slipcas.analysis.load_result``)."""
    from slipcas.analysis import load_result

    data = Path(__file__).resolve().parent / "data"
    for name in ("continuation_theta", "continuation_k_conservative"):
        res = load_result(data / f"{name}.npz")
        fig = res.plot()  # no target: a new figure
        fig.suptitle(res.summary(), fontsize=9)
        fig.savefig(out / f"analysis_{name}.png", dpi=110)
        plt.close("all")
    for name in ("viability_vibly", "basin_adaptive", "parameter_basin_adaptive"):
        res = load_result(data / f"{name}.npz")
        res.plot().savefig(out / f"analysis_{name}.png", dpi=110)
        plt.close("all")


def robustness_figure(out: Path) -> None:
    """The robot-loop page's robustness figure, drawn from the study saved in ``data/``
    (``slipcas robustness --model tdslip --size small``, reloaded with
    ``slipcas.control.studies.robustness.load``)."""
    from slipcas.control.studies.robustness import load, plot

    path = Path(__file__).resolve().parent / "data" / "robustness_tdslip.csv"
    if path.is_file():
        plot(load(path, model="tdslip"), out / "robustness_tdslip.png")


def main(out_dir: str = ".") -> int:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    geometry(out)
    architecture(out)
    model, ref = _stride()
    stride(out, model, ref)
    torque_ramp(out, model, ref)
    identification_overview(out)
    analysis_figures(out)
    robustness_figure(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
