"""A new user's first look: ``dir()`` lists every public name, the version lives once,
long work shows progress, first-time compilation says so, results plot themselves."""
from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

DIR_CHECK = r"""
import sys, slipcas, slipcas.control as c, slipcas.identification as i
lazy_before = [m for m in ("slipcas.control.adaptive", "slipcas.control.deadbeat.table", "slipcas.models.slip")
               if m in sys.modules]
listed = {m.__name__: [n for n in m.__all__ if n not in dir(m)] for m in (slipcas, c, i)}
lazy_after_dir = [m for m in ("slipcas.control.adaptive", "slipcas.control.deadbeat.table", "slipcas.models.slip")
                  if m in sys.modules]
unresolved = [f"{m.__name__}.{n}" for m in (slipcas, c, i) for n in m.__all__ if getattr(m, n, None) is None]
print(lazy_before, listed, lazy_after_dir, unresolved,
      "AdaptiveController" in dir(c), "control" in dir(slipcas), "Slip" in dir(slipcas))
"""


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_dir_lists_every_public_name_and_stays_lazy():
    """Fresh interpreter: dir() shows the lazy names (AdaptiveController, Slip) without
    importing their modules, and every name in ``__all__`` resolves."""
    out = subprocess.run([sys.executable, "-c", DIR_CHECK], capture_output=True, text=True,
                         timeout=120, check=True).stdout.strip()
    empty = {"slipcas": [], "slipcas.control": [], "slipcas.identification": []}
    assert out == f"[] {empty} [] [] True True True"


def test_subpackages_are_attributes():
    import slipcas
    import slipcas.control

    assert slipcas.control is sys.modules["slipcas.control"]
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        slipcas.nope  # noqa: B018


def test_version_lives_in_one_place():
    """pyproject.toml takes the version from slipcas/_version.py; no second literal."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    import slipcas

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    attr = project["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "slipcas._version.__version__"
    assert slipcas.__version__.count(".") == 2


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _draw(stream, n=5, **kw) -> str:
    from slipcas.progress import Progress

    with Progress(n, label="study slip", stream=stream, min_interval=0.0, **kw) as bar:
        for _ in range(n):
            bar.update(1)
    assert bar.done == n and bar.rate() > 0
    return stream.getvalue()


def test_progress_is_tqdm_on_a_terminal_only_unless_forced():
    """Terminal: tqdm redraws in place (carriage returns); a log (not a terminal) gets
    nothing, or with ``force`` one plain line per redraw; ``enabled=False`` wins."""
    from tqdm import tqdm

    from slipcas.progress import Progress

    assert isinstance(Progress(1, stream=io.StringIO())._bar, tqdm)
    tty = _draw(_Tty())
    assert "\r" in tty and "study slip: 100%" in tty and "5/5" in tty and tty.endswith("\n")
    assert _draw(io.StringIO()) == ""
    assert _draw(io.StringIO(), force=True, enabled=False) == ""
    log = _draw(io.StringIO(), force=True)
    lines = log.splitlines()
    assert "\r" not in log and len(lines) >= 2
    assert all(line.startswith("study slip:") for line in lines) and "5/5" in lines[-1]


def _result(n=6, p_true=(1200.0, 8.0), adapt_from=2):
    """A SimulationResult built by hand (no simulator): known numbers to find in the plot."""

    from slipcas.control import SimulationResult

    s = np.arange(n + 1, dtype=float)
    X = np.column_stack([1.5 - 0.04 * 0.5 ** s, 2.0 + 0.07 * 0.5 ** s])
    goal = np.tile([1.5, 2.0], (n, 1))
    p_hat = np.column_stack([1440.0 - 30 * s, 9.6 - 0.2 * s])
    nan = np.full(n, np.nan)
    return SimulationResult(
        X=X, goal=goal, u=np.zeros((n, 3)), p_hat=p_hat, p_true=np.tile(p_true, (n, 1)),
        X_pred=np.full((n, 2), np.nan), error=np.full((n, 2), np.nan), adapted=s[:-1] >= adapt_from,
        update_status=["ok"] * n, control_status=["ok"] * n, cond=nan, t_td=nan, t_b=nan, t_lo=nan,
        t_stride=nan, t=s, adapt_from=adapt_from, label="hand-made")


def test_simulation_plot_returns_the_figure_with_the_data_and_units():

    res = _result()
    fig = res.plot()
    try:
        axes = fig.axes
        assert len(axes) == 4
        labels = [ax.get_ylabel() for ax in axes]
        assert labels == ["apex height z [m]", "forward speed ẏ [m/s]", "spring k [N/m]", "damping d [N s/m]"]
        for ax, col in zip(axes[:2], (0, 1)):
            reached, goal = ax.get_lines()[:2]
            np.testing.assert_array_equal(reached.get_ydata(), res.X[:, col])
            np.testing.assert_array_equal(goal.get_ydata(), res.goal[:, col])
            np.testing.assert_array_equal(goal.get_xdata(), np.arange(1, res.n_strides + 1))  # goal[n] -> apex n+1
        for ax, col in zip(axes[2:], (0, 1)):
            np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), res.p_hat[:, col])
            truth = ax.patches[0]  # the true value, one step per stride
            assert "true (plant)" == truth.get_label()
            np.testing.assert_array_equal(truth.get_data().values, res.p_true[:, col])
        assert [t.get_text() for t in axes[0].get_legend().get_texts()][-1] == "adapting from stride 2"
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    unknown = _result(p_true=(np.nan, np.nan)).plot()  # plant that does not report its truth
    assert all(not ax.patches for ax in unknown.axes)
    plt.close(unknown)


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_simulation_plot_writes_all_or_nothing(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    res = _result()
    out = tmp_path / "run.png"
    assert res.plot(out) == str(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert res.plot(tmp_path / "run.svg").endswith("run.svg") and (tmp_path / "run.svg").stat().st_size > 1000
    before = out.read_bytes()

    def broken(self, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(OSError, match="disk full"):
        res.plot(out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.png", "run.svg"]  # no temporary left


@pytest.mark.parametrize("name,match", [("run.txt", "extension"), ("run", "extension"),
                                        ("missing/run.png", "does not exist")])
def test_simulation_plot_checks_the_path_first(tmp_path, monkeypatch, name, match):
    import slipcas.control.simulation.result_plot as rp

    monkeypatch.setattr(rp, "draw_result", lambda *a: pytest.fail("drew before checking the path"))
    from slipcas import ArgumentError

    with pytest.raises(ArgumentError, match=match) as err:
        _result().plot(tmp_path / name)
    assert name.split("/")[-1] in str(err.value) or "missing" in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_first_compilation_says_what_and_how_long_once(tmp_path, monkeypatch, capfd):
    """A real build of a tiny Function prints one stderr line (name, estimate, folder); loading
    the cached library, in this process or after forgetting it, prints nothing."""
    import casadi as ca

    import slipcas.backends.compiled as comp

    folder = tmp_path / "libs"
    monkeypatch.setenv("SLIPCAS_CACHE", str(folder))
    x = ca.SX.sym("x")
    f = ca.Function("discover_tiny", [x], [ca.sin(x) * 3])
    lib = comp.build_library(f)
    err = capfd.readouterr().err.splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("slipcas: compiling discover_tiny (") and "first use on this machine, about 1 s" in err[0]
    assert err[0].endswith(f"cached in {folder})")
    assert comp.build_library(f) == lib
    monkeypatch.setattr(comp, "_VERIFIED", {})  # as a new process: verify the cached file again
    assert np.ravel(comp.NativeFunction(f)(0.5))[0] == pytest.approx(3 * np.sin(0.5), rel=1e-15)
    assert capfd.readouterr().err == ""


def test_compile_time_estimate_matches_the_measured_table():
    """The estimate behind the message, against the timings it was fitted to (C size, s)."""
    from slipcas.backends.compiled import _about, compile_time_estimate

    for c_bytes, measured in [(6_809_051, 220.1), (2_035_735, 42.2), (106_314, 0.73), (52_957, 0.57)]:
        assert compile_time_estimate(c_bytes) == pytest.approx(measured, rel=0.5)
    assert [_about(s) for s in (0.2, 4.4, 42.0, 300.0)] == ["about 1 s", "about 4 s", "about 40 s", "about 5 min"]


def _study_result(tmp_path):
    """A StudyResult by hand: 2 configurations x 3 k deviations x 2 d deviations."""
    from slipcas.control.studies.engine import CONVERGED
    from slipcas.control.studies.montecarlo import StudyResult

    k_dev, d_dev = np.meshgrid([0.8, 1.0, 1.2], [0.9, 1.1])
    k_dev, d_dev = np.tile(k_dev.ravel(), 2), np.tile(d_dev.ravel(), 2)
    config = np.array(["nonadaptive"] * 6 + ["aas"] * 6)
    err = np.abs(k_dev - 1) + np.abs(d_dev - 1) + 0.01
    rows = {"config": config, "status": np.array([CONVERGED] * 12), "k_dev": k_dev, "d_dev": d_dev,
            "sse_a": err, "sse_k": 10 * err, "sse_d": 20 * err}
    table = [{"config": "nonadaptive"}, {"config": "aas"}]
    return StudyResult(out=tmp_path, rows=rows, table=table, text="", wall_time=0.0, runs_done=12,
                       figures=[], model="slip")


def test_study_plot_writes_both_figures(tmp_path):
    res = _study_result(tmp_path)
    other = tmp_path / "figs"
    other.mkdir()
    paths = res.plot(other)
    assert [p.name for p in paths] == ["fig_tracking.png", "fig_estimation.png"]
    assert all(p.parent == other and p.read_bytes()[:4] == b"\x89PNG" for p in paths)
    assert sorted(p.name for p in other.iterdir()) == ["fig_estimation.png", "fig_tracking.png"]  # no temporaries
    from slipcas import ArgumentError

    with pytest.raises(ArgumentError, match="missing"):
        res.plot(tmp_path / "missing")
