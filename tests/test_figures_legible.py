"""Figures, looked at and then checked: the identification overview at column width (3.5 in,
every font >= 7 pt, no two labels on top of each other), the gait legend off the curve,
whole-stride ticks on every axis that counts strides, units in the robustness and scenario
CSV headers, a given mass shown as given."""
import csv
import itertools
import math

import hoplog_reference as ref
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.text import Text  # noqa: E402

from slipcas.identification import example_run_logs, read_hop_log  # noqa: E402
from slipcas.identification import plotting as hop_plotting  # noqa: E402
from slipcas.identification.running import gait_metrics, read_run_log, segment_run  # noqa: E402
from slipcas.identification.running import plotting as run_plotting  # noqa: E402
from slipcas.identification.segmentation import segment  # noqa: E402


@pytest.fixture(scope="module")
def hop_seg(tmp_path_factory):
    path, _truth = ref.make_case("glitch", 0, directory=tmp_path_factory.mktemp("ov"))
    return segment(read_hop_log(path), ref.ROBOT["rho0"])


@pytest.fixture(scope="module")
def gait():
    seg = segment_run(read_run_log(str(example_run_logs()[0])), 0.225)
    return run_plotting._GaitData.of(seg, gait_metrics(seg))


def _undrawn_tick_labels(fig) -> set:
    """Tick labels outside their axis' view (matplotlib keeps them, but does not draw them)."""
    out = set()
    for ax in fig.axes:
        for axis, (lo, hi) in ((ax.xaxis, sorted(ax.get_xlim())), (ax.yaxis, sorted(ax.get_ylim()))):
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if not lo - 1e-9 <= tick.get_loc() <= hi + 1e-9:
                    out |= {id(tick.label1), id(tick.label2)}
    return out


def _texts(fig):
    """(text, its box in pixels) of every text drawn."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    hidden = _undrawn_tick_labels(fig)
    return [(t, t.get_window_extent(r)) for t in fig.findobj(Text)
            if id(t) not in hidden and t.get_visible() and t.get_text().strip() and t.get_alpha() != 0]


def test_overview_is_column_wide_with_fonts_of_7pt_and_no_overlapping_labels(hop_seg):
    fig = hop_plotting._overview_figure(hop_seg, theta=[2350.0, 6.09, 2.58], m_leg=0.3)
    try:
        assert fig.get_size_inches()[0] == pytest.approx(3.5)
        texts = _texts(fig)
        small = [(t.get_text(), t.get_fontsize()) for t, _ in texts if t.get_fontsize() < 7.0]
        assert not small, small
        fw, fh = fig.bbox.width, fig.bbox.height
        for t, bb in texts:  # nothing cut off at the figure's edges
            assert bb.x0 >= -1 and bb.x1 <= fw + 1 and bb.y0 >= -1 and bb.y1 <= fh + 1, t.get_text()
        clash = [(a.get_text(), b.get_text()) for (a, ba), (b, bb) in itertools.combinations(texts, 2)
                 if ba.overlaps(bb) and ba.intersection(ba, bb).width * ba.intersection(ba, bb).height > 4]
        assert not clash, clash
    finally:
        plt.close(fig)


def test_gait_height_vs_time_legend_is_off_the_curve(gait):
    fig = run_plotting._fig_height_vs_time(plt, gait)
    try:
        fig.tight_layout()
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        ax = fig.axes[0]
        leg = ax.get_legend().get_window_extent(r)
        line = ax.get_lines()[0]
        assert line.get_label().startswith("hip height")
        data = line.get_window_extent(r)
        assert not leg.overlaps(data) and not leg.overlaps(ax.get_window_extent(r))
    finally:
        plt.close(fig)


def _integers(ticks):
    ticks = np.asarray(ticks, float)
    return ticks.size > 0 and np.allclose(ticks, np.round(ticks))


def test_stride_axes_have_whole_stride_ticks(gait):
    fig = run_plotting._fig_duty_cycle(plt, gait)
    try:
        ax = fig.axes[0]
        assert ax.get_xlabel() == "stride number"
        lo, hi = ax.get_xlim()
        assert _integers([t for t in ax.get_xticks() if lo <= t <= hi])
    finally:
        plt.close(fig)


def test_basin_colour_bar_counts_whole_strides():
    """A basin where every cell converges in one stride drew ticks 0.90, 0.925, ... 1.10."""
    from types import SimpleNamespace

    from slipcas.analysis.plots import plot_basin

    res = SimpleNamespace(converged=np.ones((3, 4), bool), strides_to_converge=np.ones((3, 4), int),
                          ydot_grid=np.linspace(1.8, 2.2, 4), z_grid=np.linspace(1.4, 1.6, 3),
                          X_goal=[1.5, 2.0], controller="deadbeat", p_hat_ratio=(1.0, 1.0))
    fig, ax = plt.subplots()
    try:
        plot_basin(res, ax)
        fig.canvas.draw()
        cbar = fig.axes[-1]
        ticks = [t for t in cbar.get_yticks() if cbar.get_ylim()[0] <= t <= cbar.get_ylim()[1]]
        assert ticks == [1.0]
    finally:
        plt.close(fig)


def test_robustness_csv_header_carries_units_and_reads_back(tmp_path):
    from slipcas.control.studies import robustness as rb

    rows = [dict(axis="noise", level=0.1, config="aas", estimator="newton", seed=0, status="ok",
                 sse_a=0.25, sse_k=1.5, sse_d=2.5, jit_k=0.3, jit_d=0.01),
            dict(axis="tau_max", level=math.inf, config="exact", estimator="ekf", seed=1, status="ok",
                 sse_a=0.5, sse_k=0.5, sse_d=0.75, jit_k=0.2, jit_d=0.02)]
    res = rb.RobustnessResult(model="tdslip", rows=rows)
    rb.save(res, tmp_path / "r.csv")
    with open(tmp_path / "r.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert {"sse_a [%]", "sse_k [%]", "sse_d [%]", "jit_k [N/m]", "jit_d [N s/m]", "level_unit"} <= set(header)
    back = rb.load(tmp_path / "r.csv")
    assert [r["level_unit"] for r in csv.DictReader(open(tmp_path / "r.csv"))] == ["x (5 mm, 0.05 m/s)", "N m"]
    for a, b in zip(rows, back.rows):
        assert {k: b[k] for k in rb.COLUMNS} == a
    plain = tmp_path / "plain.csv"  # a file of an earlier version: names without units
    plain.write_text(",".join(rb.COLUMNS) + "\nnoise,0.1,aas,newton,0,ok,0.25,1.5,2.5,0.3,0.01\n")
    assert rb.load(plain).rows[0]["sse_d"] == 2.5


def test_scenario_csv_header_carries_units():
    from slipcas import Slip, TdSlip
    from slipcas.cli.scenario import csv_header_with_units

    head = "label,stride,t,z,ydot,theta_td,rho_td,rho_lo,k_hat,d_hat,e_z,adapted,err_a_pct,run_status"
    cols = csv_header_with_units(head, Slip()).split(",")
    assert cols == ["label", "stride", "t [s]", "z [m]", "ydot [m/s]", "theta_td [rad]", "rho_td [m]", "rho_lo [m]",
                    "k_hat [N/m]", "d_hat [N s/m]", "e_z [m]", "adapted", "err_a_pct [%]", "run_status"]
    assert "tau0 [N m]" in csv_header_with_units("tau0,t_f", TdSlip()).split(",")


def test_a_given_mass_is_shown_as_given_not_as_an_estimate(hop_seg):
    fig = hop_plotting._overview_figure(hop_seg, theta=[2350.0, 6.09, 3.0000000000000004], m_leg=0.3,
                                        m_given=3.0)
    try:
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        model = next(t for t in labels if t.startswith("model"))
        assert "m = 3 kg (given)" in model and "3.000" not in model
    finally:
        plt.close(fig)
    assert hop_plotting._mass_text(3.0000000000000004, 3.0) == "m = 3 kg (given)"
    assert hop_plotting._mass_text(2.5781, None) == "m = 2.578 kg"


@pytest.mark.slow  # an identification (~3 s)
def test_identify_with_a_given_mass_says_given_in_text_and_figures(tmp_path, monkeypatch):
    import matplotlib.figure

    from slipcas.identification import EXAMPLE_RHO0, example_logs, identify

    res = identify(example_logs()[:2], rho0=EXAMPLE_RHO0, m=3.0)
    text = res.summary()
    m_row = next(ln for ln in text.splitlines() if ln.strip().startswith("m "))
    assert "(given)" in m_row and "3.0000000" not in text and "[3, 3]" not in text
    drawn = []
    real = matplotlib.figure.Figure.savefig

    def keep(self, *a, **k):
        drawn.append(self)
        return real(self, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    res.plot(str(tmp_path / "fit.png"))
    titles = [ax.get_title() for ax in drawn[0].axes]
    assert any("m = 3 kg (given)" in t for t in titles), titles
    legends = [t.get_text() for f in drawn[1:] for leg in f.legends for t in leg.get_texts()]
    assert any("m = 3 kg (given)" in t for t in legends), legends
