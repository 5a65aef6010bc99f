"""Deadbeat tables (issue 12, point 6): a validated load (ValueError naming file and
field), lookups next to an infeasible cell (feasible corners, or refine=True), messages
in values with units, the exact map by default with the AAS miss measured at build.

Independent reference: the scipy DOP853 stride (slipcas.maps.reference.reference_stride).
"""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from slipcas import TdSlip
from slipcas.cli import main
from slipcas.control import DeadbeatTable, InfeasibleGoal, build_table
from slipcas.control.deadbeat.table import TableFileError
from slipcas.maps.reference import reference_stride

BOX = dict(z=(0.29, 0.31, 2), ydot=(1.45, 1.55, 2), z_goal=(0.28, 0.32, 3), ydot_goal=(1.4, 1.6, 3))
TINY = dict(z=(0.3, 0.3, 1), ydot=(1.5, 1.5, 1), z_goal=(0.29, 0.31, 2), ydot_goal=(1.45, 1.55, 2))


#: the issue's new user: a 3 kg TD-SLIP robot (one instance, so its maps are built once)
ROBOT = TdSlip(m=3.0)


@pytest.fixture(scope="module")
def table():
    return build_table(ROBOT, progress=False, **BOX)


@pytest.fixture(scope="module")
def saved(table, tmp_path_factory):
    d = tmp_path_factory.mktemp("tab")
    _, npz = table.save(d / "t.csv")
    return npz


def _rewrite(src, dst, **changes):
    """Copy the table file ``src`` to ``dst`` with some arrays changed (None drops one)."""
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    np.savez(dst, **arrays)
    return dst


def test_load_round_trip(table, saved):
    back = DeadbeatTable.load(saved)
    X, Xg = [0.3, 1.5], [0.305, 1.52]
    np.testing.assert_array_equal(back(X, Xg), table(X, Xg))
    assert back.info["exact_miss"] == table.info["exact_miss"]


def test_truncated_empty_and_foreign_files(saved, tmp_path):
    data = saved.read_bytes()
    cases = {"trunc.npz": data[: len(data) // 2], "empty.npz": b"", "text.npz": b"z,ydot\n1,2\n"}
    for name, blob in cases.items():
        (tmp_path / name).write_bytes(blob)
        with pytest.raises(TableFileError, match=name):  # a196c83: BadZipFile / EOFError / OSError
            DeadbeatTable.load(tmp_path / name)
    np.save(tmp_path / "one.npy", np.zeros(3))
    (tmp_path / "one.npy").rename(tmp_path / "one.npz")
    with pytest.raises(TableFileError, match="one.npz"):
        DeadbeatTable.load(tmp_path / "one.npz")
    with pytest.raises(FileNotFoundError, match="nothere.npz"):
        DeadbeatTable.load(tmp_path / "nothere.csv")
    assert issubclass(TableFileError, ValueError)


def test_missing_field_is_named(saved, tmp_path):
    for field in ("u", "axis_z_goal", "meta", "p"):
        bad = _rewrite(saved, tmp_path / f"no_{field}.npz", **{field: None})
        with pytest.raises(TableFileError, match=rf"no_{field}\.npz: field '{field}' is missing"):
            DeadbeatTable.load(bad)  # a196c83: KeyError


def test_tampered_values_are_refused(saved, table, tmp_path):
    meta = json.loads(str(np.load(saved)["meta"]))
    ax = table.axes[2].copy()
    ax[1] = np.nan
    u = table.u.copy()
    u[0, 0, 0, 0, 1] = np.nan  # one control of a feasible cell
    u_inf = table.u.copy()
    u_inf[0, 0, 1, 1, 2] = np.inf
    cases = {
        "axis_z_goal": dict(axis_z_goal=ax),  # a196c83: a NaN control from the lookup
        "axis_ydot": dict(axis_ydot=table.axes[1][::-1].copy()),
        "meta.constants.rho0": dict(meta=json.dumps({**meta, "constants": {**meta["constants"], "rho0": -0.2}})),
        "p": dict(p=np.array([-1.0, 9.0])),
        "u": dict(u=u),
        "meta.model": dict(meta=json.dumps({**meta, "model": "biped"})),
    }
    for field, change in cases.items():
        bad = _rewrite(saved, tmp_path / "bad.npz", **change)
        with pytest.raises(TableFileError, match=rf"bad\.npz: field '{field}'"):
            DeadbeatTable.load(bad)
    bad = _rewrite(saved, tmp_path / "inf.npz", u=u_inf)
    with pytest.raises(TableFileError, match="infinite"):
        DeadbeatTable.load(bad)
    bad = _rewrite(saved, tmp_path / "shape.npz", residual=np.zeros(3))
    with pytest.raises(TableFileError, match="'residual'.*shape"):
        DeadbeatTable.load(bad)


def _with_failed_cell(table, cell):
    """A copy of ``table`` whose ``cell`` failed to build (as a MAP_FAILED cell is stored)."""
    import copy

    t = copy.copy(table)  # shares the built model and solver; the arrays are copied below
    t.u, t.X_reached = table.u.copy(), table.X_reached.copy()
    t.method = table.method.astype("<U10")
    t.reason = table.reason.astype("<U64")
    t.u[cell] = np.nan
    t.X_reached[cell] = np.nan
    t.method[cell] = "infeasible"
    t.reason[cell] = "Newton MAP_FAILED (fallback off)"
    t.validate()
    return t


def test_infeasible_neighbour_cell(table):
    """Goals reachable next to one failed cell: answered over the feasible corners (a196c83
    raised InfeasibleGoal naming cell indices), or exactly with refine=True."""
    m = ROBOT
    cell = (1, 1, 1, 1)  # the middle goal of the current apex z = 0.31 m, ydot = 1.55 m/s
    t = _with_failed_cell(table, cell)
    X, Xg = np.array([0.305, 1.53]), np.array([0.303, 1.52])  # between the cell and its neighbours
    u = t(X, Xg)
    assert t.last_lookup.method == "feasible_corners"
    assert t.last_lookup.infeasible_corners == 1 and t.last_lookup.corners == 16
    miss_corners = np.linalg.norm(reference_stride(m, X, u, t.p).X_next - Xg) / np.linalg.norm(Xg)
    u_full = table(X, Xg)
    miss_full = np.linalg.norm(reference_stride(m, X, u_full, t.p).X_next - Xg) / np.linalg.norm(Xg)
    assert table.last_lookup.method == "interpolated"
    assert miss_corners < 2e-3  # the lookup tolerance of test_table.py
    u_ref, info = t.lookup(X, Xg, refine=True)
    assert info.method == "refined"
    miss_refined = np.linalg.norm(reference_stride(m, X, u_ref, t.p).X_next - Xg) / np.linalg.norm(Xg)
    assert miss_refined < 1e-8
    print(f"goal miss on the reference plant: all 16 corners {miss_full:.2e}, 15 feasible corners "
          f"{miss_corners:.2e}, refined {miss_refined:.2e}")


def test_all_corners_infeasible_message_in_values(table):
    t = _with_failed_cell(table, (1, 1, 1, 1))
    X = [t.axes[0][1], t.axes[1][1]]
    Xg = [t.axes[2][1], t.axes[3][1]]  # exactly on the failed cell
    with pytest.raises(InfeasibleGoal) as exc:
        t(X, Xg)
    msg = str(exc.value)
    assert "goal z=0.3 m, ydot=1.5 m/s" in msg and "apex z = 0.31 m, ydot = 1.55 m/s" in msg
    assert "(1, 1, 1, 1)" not in msg and "MAP_FAILED" in msg
    t(X, Xg, refine=True)  # the goal itself is reachable
    assert t.last_lookup.method == "refined"
    with pytest.raises(ValueError, match=r"z = 0.4 m is outside the table range \[0.29, 0.31\] m"):
        t([0.4, 1.5], Xg)


def test_default_map_is_exact_and_aas_miss_is_measured():
    """A 3 kg robot: the default table lands on the goal; an AAS table states its miss,
    which the scipy reference confirms."""
    m = ROBOT
    exact = build_table(m, progress=False, **TINY)
    assert exact.map_kind == "exact"
    aas = build_table(m, map="approx", progress=False, **TINY)
    X = np.array([0.3, 1.5])
    worst = np.zeros(2)
    for i in range(2):
        for j in range(2):
            Xg = np.array([exact.axes[2][i], exact.axes[3][j]])
            r = reference_stride(m, X, exact(X, Xg), exact.p).X_next
            assert np.all(np.abs(r - Xg) / Xg < 1e-8)
            r = reference_stride(m, X, aas(X, Xg), aas.p).X_next
            worst = np.maximum(worst, np.abs(r - Xg) / Xg)
    miss = aas.info["exact_miss"]
    assert miss["points"] == 4
    np.testing.assert_allclose([miss["z_max"], miss["ydot_max"]], worst, rtol=1e-4)
    assert worst.max() > 1e-3  # the AAS table does miss (percent order), and says so
    assert exact.info["exact_miss"]["z_max"] < 1e-8 and exact.info["exact_miss"]["ydot_max"] < 1e-8
    print(f"3 kg TD-SLIP AAS table misses by {100 * worst[0]:.2f} % in z, {100 * worst[1]:.2f} % in ydot")


def test_help_states_default_map_and_aas_miss(capsys):
    with pytest.raises(SystemExit):
        main(["table", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "default exact" in text and "miss" in text


@pytest.fixture
def full_tmpfs(tmp_path):
    """A small tmpfs filled to the last block: the probe file (empty) can be created,
    but any data written fails with ENOSPC (root ignores permissions, not a full disk)."""
    d = tmp_path / "full"
    d.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(d)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        with open(d / "filler", "wb") as fh:
            while True:
                fh.write(b"\0" * 4096)
                fh.flush()
    except OSError:
        pass
    yield d
    subprocess.run(["umount", str(d)], check=False)


def test_cli_write_failure_after_build_leaves_nothing(full_tmpfs, capsys):
    code = main(["table", "--model", "tdslip", "--mass", "3", "--map", "approx", "--quiet", "--z", "0.3", "0.3", "1",
                 "--ydot", "1.5", "1.5", "1", "--z-goal", "0.29", "0.31", "2", "--ydot-goal", "1.45", "1.55", "2",
                 "--out", str(full_tmpfs / "t.csv"), "--plot", str(full_tmpfs / "t.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot write" in err[0] and "Traceback" not in err[0]
    assert sorted(p.name for p in full_tmpfs.iterdir()) == ["filler"]  # a196c83: a partial t.csv
