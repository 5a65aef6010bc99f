"""Deadbeat tables: interpolated controls reach the goal on the independent scipy plant,
files carry units and reasons, the lookup refuses what it cannot answer, the CLI works."""
from __future__ import annotations

import csv

import numpy as np
import pytest

from slipcas import Slip, TdSlip
from slipcas.cli import main
from slipcas.control import DeadbeatLimits, DeadbeatTable, InfeasibleGoal, build_table
from slipcas.maps.reference import reference_stride

BOXES = {
    "slip": dict(z=(1.45, 1.55, 4), ydot=(1.9, 2.1, 4), z_goal=(1.4, 1.6, 4), ydot_goal=(1.8, 2.2, 4)),
    "tdslip": dict(z=(0.29, 0.31, 4), ydot=(1.45, 1.55, 4), z_goal=(0.28, 0.32, 4), ydot_goal=(1.4, 1.6, 4)),
}
#: stated lookup tolerance: relative apex error on the exact plant of a control
#: interpolated from a 4-point-per-axis exact-map table over the boxes above
LOOKUP_TOL = 2e-3


@pytest.fixture(scope="module", params=["slip", "tdslip"])
def built(request):
    m = Slip() if request.param == "slip" else TdSlip()
    return m, build_table(m, map="exact", progress=False, **BOXES[request.param])


def test_off_grid_lookup_reaches_goal_on_reference_plant(built):
    m, tab = built
    box = BOXES[m.name]
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = np.array([rng.uniform(b[0], b[1]) for b in box.values()])
        X, Xg = q[:2], q[2:]
        u = tab(X, Xg)
        ref = reference_stride(m, X, u, tab.p).X_next
        assert np.linalg.norm(ref - Xg) / np.linalg.norm(Xg) < LOOKUP_TOL


def test_grid_nodes_are_exact_deadbeat(built):
    m, tab = built
    idx = (1, 2, 3, 0)
    X = np.array([tab.axes[0][idx[0]], tab.axes[1][idx[1]]])
    Xg = np.array([tab.axes[2][idx[2]], tab.axes[3][idx[3]]])
    ref = reference_stride(m, X, tab(X, Xg), tab.p).X_next
    assert np.linalg.norm(ref - Xg) / np.linalg.norm(Xg) < 1e-9


def test_save_load_csv_units(built, tmp_path):
    m, tab = built
    csv_path, npz_path = tab.save(tmp_path / "tab.csv")
    with open(csv_path) as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    assert head[:4] == ["z [m]", "ydot [m/s]", "z_goal [m]", "ydot_goal [m/s]"]
    assert "theta_td [rad]" in head and ("rho_lo [m]" in head or "tau0 [N m]" in head)
    assert len(rows) == 1 + tab.u[..., 0].size
    back = DeadbeatTable.load(npz_path)
    X, Xg = [np.mean(BOXES[m.name]["z"][:2]), np.mean(BOXES[m.name]["ydot"][:2])], \
        [np.mean(BOXES[m.name]["z_goal"][:2]), np.mean(BOXES[m.name]["ydot_goal"][:2])]
    np.testing.assert_array_equal(back(X, Xg), tab(X, Xg))


def test_lookup_outside_grid_raises(built):
    m, tab = built
    with pytest.raises(ValueError, match="z"):
        tab([10.0, tab.axes[1][0]], [tab.axes[2][0], tab.axes[3][0]])
    with pytest.raises(ValueError, match="X"):
        tab([np.nan, 1.0], [1.0, 1.0])


def test_infeasible_cells_marked_and_refused(tmp_path):
    m = TdSlip()
    tab = build_table(m, z=(0.3, 0.3, 1), ydot=(1.5, 1.5, 1), z_goal=(0.3, 0.34, 2), ydot_goal=(1.5, 1.5, 1),
                      limits=DeadbeatLimits(tau_max=2.0), progress=False, map="approx")
    bad = ~tab.feasible
    assert bad.any() and all(r for r in tab.reason[bad])
    csv_path, _ = tab.save(tmp_path / "t.csv")
    text = open(csv_path).read()
    assert "infeasible" in text
    with pytest.raises(InfeasibleGoal):
        tab([0.3, 1.5], [0.34, 1.5])


def test_cli_table_and_plot(tmp_path, capsys):
    out = tmp_path / "td.csv"
    png = tmp_path / "td.png"
    code = main(["table", "--model", "tdslip", "--map", "approx", "--z", "0.28", "0.32", "3", "--ydot", "1.4", "1.6", "3",
                 "--z-goal", "0.28", "0.32", "4", "--ydot-goal", "1.4", "1.6", "4", "--quiet",
                 "--out", str(out), "--plot", str(png)])
    assert code == 0
    assert out.exists() and out.with_suffix(".npz").exists() and png.stat().st_size > 10000
    assert "144 cells" in capsys.readouterr().out
    assert main(["table", "--model", "slip", "--k", "-1", "--out", str(tmp_path / "x.csv")]) == 2
    assert not (tmp_path / "x.csv").exists()
    assert main(["table", "--model", "slip", "--out", str(tmp_path / "nodir" / "x.csv")]) == 2


def test_cli_bad_plot_extension_writes_nothing(tmp_path, capsys):
    """a196c83: --plot p.xyz failed with rc 1 after the CSV and NPZ were written."""
    out = tmp_path / "t.csv"
    assert main(["table", "--model", "slip", "--out", str(out), "--plot", str(tmp_path / "p.xyz")]) == 2
    assert "--plot" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_cli_help_states_units(capsys):
    with pytest.raises(SystemExit):
        main(["table", "--help"])
    text = capsys.readouterr().out
    for unit in ("[m]", "[m/s]", "[N/m]", "[N s/m]", "[rad]", "[N m]", "[s]"):
        assert unit in text


def test_build_advances_its_progress_bar_per_chunk_and_chunks_change_nothing(monkeypatch):
    """The bar steps once per task of cells (not once at the end), drawn into a log stream;
    the controls do not depend on how the grid is cut into tasks."""
    import io

    from slipcas.control.deadbeat import table as tmod
    from slipcas.progress import Progress

    stream, updates = io.StringIO(), []

    class LogBar(Progress):
        def __init__(self, total, label="", enabled=True, **_):
            super().__init__(total, label, enabled=enabled, force=True, stream=stream, min_interval=0.0)

        def update(self, n=1):
            updates.append(n)
            super().update(n)

    monkeypatch.setattr(tmod, "Progress", LogBar)
    monkeypatch.setattr(tmod, "exact_miss", lambda *a, **k: {})  # not under test here (an exact-map build)
    box = dict(z=(1.45, 1.55, 2), ydot=(1.9, 2.1, 2), z_goal=(1.4, 1.6, 3), ydot_goal=(1.8, 2.2, 3))
    m = Slip()
    tab = build_table(m, map="approx", fallback=False, **box)
    n = 36
    assert tmod.chunk_size(n) == tmod.MIN_CHUNK and len(updates) == -(-n // tmod.MIN_CHUNK) >= 3
    assert sum(updates) == n and updates[0] == tmod.MIN_CHUNK
    assert len([ln for ln in stream.getvalue().splitlines() if "slip table" in ln]) >= 3
    # the whole grid in one batched call gives the same controls
    db = tmod.Deadbeat(m, map="approx")
    grid = np.stack(np.meshgrid(*tab.axes, indexing="ij"), axis=-1).reshape(-1, 4)
    batch = db.batch(n)
    out = dict(zip(batch.name_out(), batch(grid[:, :2].T, grid[:, 2:].T, np.tile(tab.p[:, None], (1, n)))))
    ok = np.asarray(out["status"]).ravel() == 0
    assert ok.any()
    np.testing.assert_array_equal(np.asarray(out["u"]).T[ok], tab.u.reshape(-1, 3)[ok])
    assert np.all(np.isnan(tab.u.reshape(-1, 3)[~ok]))


@pytest.mark.parametrize("n, chunk", [(1, 1), (16, 16), (36, 16), (625, 32), (10**6, 2000)])
def test_chunk_size(n, chunk):
    from slipcas.control.deadbeat.table import chunk_size

    assert chunk_size(n) == chunk
