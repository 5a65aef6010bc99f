"""Logs with epoch timestamps (issue 28, item 4): exclusions are printed in seconds from
the log's first sample with the absolute time beside, and the overview's time axis shows
log-relative seconds, not a ``+1.734e9`` offset. The log is the shipped raw logger file
(held, dropped, lifted by hand) with 1 734 000 000 s added to every stamp."""
import re

import matplotlib

matplotlib.use("Agg")
import pytest  # noqa: E402

from slipcas.identification import (  # noqa: E402
    EXAMPLE_M_LEG,
    EXAMPLE_READ_OPTIONS,
    EXAMPLE_RHO0,
    example_logs,
    identify,
    read_hop_log,
)
from slipcas.identification.log_io import HopLog  # noqa: E402

EPOCH = 1_734_000_000.0


@pytest.fixture(scope="module")
def logs():
    path = example_logs("raw")[0]
    log = read_hop_log(path, **EXAMPLE_READ_OPTIONS.get(path.name, {}))
    t = log.t - log.t[0]
    rel = HopLog.from_arrays(t, log.z, name="rel.csv")
    ep = HopLog.from_arrays(t + EPOCH, log.z, name="epoch.csv")
    return rel, ep


@pytest.fixture(scope="module")
def fits(logs):
    return [identify([lg], rho0=EXAMPLE_RHO0, m_leg=EXAMPLE_M_LEG) for lg in logs]


def _spans(text):
    return re.findall(r"(\d+\.\d{3})-(\d+\.\d{3}) s", text.split("excluded from the fit")[1])


def test_exclusions_in_log_relative_seconds_with_the_absolute_beside(logs, fits):
    rel, ep = fits
    s_rel, s_ep = rel.summary(), ep.summary()
    assert _spans(s_rel) and _spans(s_ep)[: len(_spans(s_rel))] == _spans(s_rel)
    first = _spans(s_ep)[0][0]
    assert f"{first}-" in s_ep and f"(at {float(first) + EPOCH:.3f}"[:15] in s_ep
    assert "1734000" in s_ep and "1734000" not in s_rel


def test_overview_axis_has_no_epoch_offset(logs, tmp_path, monkeypatch):
    import matplotlib.figure

    from slipcas.identification import segment
    from slipcas.identification.plotting import plot_overview

    drawn = []
    real = matplotlib.figure.Figure.savefig

    def keep(self, *a, **k):
        drawn.append(self)
        return real(self, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    seg = segment(logs[1], EXAMPLE_RHO0)
    plot_overview(seg, tmp_path / "ov.png")
    fig = drawn[-1]
    fig.canvas.draw()
    rows = [ax for ax in fig.axes if ax.get_ylabel().startswith("height")]
    assert rows
    for ax in rows:
        assert ax.xaxis.get_major_formatter().get_offset() in ("", None)
        ticks = [t.get_text().replace("\u2212", "-") for t in ax.get_xticklabels() if t.get_text()]
        assert ticks and all(abs(float(x)) < 1e4 for x in ticks), ticks
    assert "t0 = 1734000000" in rows[-1].get_xlabel()
