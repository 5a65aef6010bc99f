"""plot_overview: validated before any work, writes every format, draws what it says."""
import hoplog_reference as ref
import matplotlib
import pytest

from slipcas.identification import read_hop_log
from slipcas.identification.plotting import plot_overview
from slipcas.identification.segmentation import segment

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def seg(tmp_path_factory):
    path, truth = ref.make_case("glitch", 0, directory=tmp_path_factory.mktemp("ov"))
    return segment(read_hop_log(path), ref.ROBOT["rho0"])


@pytest.mark.parametrize("ext,magic", [(".png", b"\x89PNG"),
                                       pytest.param(".pdf", b"%PDF", marks=pytest.mark.slow)])
def test_writes_each_format(seg, tmp_path, ext, magic):
    out = plot_overview(seg, tmp_path / f"o{ext}", theta=[2350, 6.09, 2.58], m_leg=0.3)
    assert out.endswith(ext)
    assert (tmp_path / f"o{ext}").read_bytes()[:len(magic)] == magic


def test_svg_has_units_reasons_and_model(seg, tmp_path):
    out = plot_overview(seg, tmp_path / "o.svg", theta=[2350, 6.09, 2.58], m_leg=0.3)
    txt = open(out).read()
    for words in ("height z [m]", "time t [s]", "held still (no ballistic motion)",
                  "stride dropped: contains outlier", "glitch", "k = 2350 N/m", "apex (measured) [m]",
                  "bottom (measured) [m]", "ρ0 = 0.225 m"):
        assert words in txt, words


def test_bad_extension_is_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match=r"\.png, \.pdf, \.svg"):
        plot_overview(None, tmp_path / "o.jpg")  # None: nothing was looked at
    with pytest.raises(ValueError, match="does not exist"):
        plot_overview(None, tmp_path / "missing" / "o.png")


@pytest.mark.parametrize("theta,m_leg,words", [([2350, 6.09], 0.3, "theta must be"),
                                               ([2350, -1, 2.58], 0.3, "theta must be"),
                                               ([2350, 6.09, 2.58], None, "m_leg")])
def test_bad_model_arguments(seg, tmp_path, theta, m_leg, words):
    with pytest.raises(ValueError, match=words):
        plot_overview(seg, tmp_path / "o.png", theta=theta, m_leg=m_leg)
    assert not (tmp_path / "o.png").exists()


def test_long_log_wraps_onto_rows(seg, tmp_path, monkeypatch):
    from slipcas.identification import plotting

    monkeypatch.setattr(plotting, "ROW_SECONDS", 1.2)  # the 3.3 s log as if it were long
    out = plot_overview(seg, tmp_path / "rows.svg")
    assert open(out).read().count("height z [m]") == 3
