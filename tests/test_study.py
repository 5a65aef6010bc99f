"""The study (issue 6): smoke end to end, the engine against simulate(), resuming a
killed run, same seed -> same results, a Dask LocalCluster run equal to the local one."""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from slipcas.control.adaptive.controller import AdaptiveController
from slipcas.control.simulation.loop import simulate
from slipcas.control.simulation.plants import plant_from_model
from slipcas.control.studies.engine import ChunkTask, is_steady, run_chunk
from slipcas.control.studies.montecarlo import COLUMNS, read_runs, run_study

TINY = (2, 2, 2, 1, 2, 2)  # 32 runs per configuration


def _rows(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return sorted(((r["config"], int(r["index"])), {k: v for k, v in r.items() if k != "chunk"}) for r in rows)


def test_smoke_study_end_to_end(tmp_path, capsys):
    from slipcas.cli import main

    code = main(["study", "--model", "slip", "--size", "smoke", "--jobs", "1", "--out", str(tmp_path),
                 "--quiet", "--no-compile"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "6.56 ± 4.6" in printed and "Non-adaptive" in printed  # the thesis' Table 3.2 beside ours
    rows = read_runs(tmp_path / "runs.csv")
    with open(tmp_path / "runs.csv") as fh:
        header = fh.readline().strip().split(",")
    assert header == COLUMNS
    assert len(rows["config"]) == 4 * 16
    for name in ("table.txt", "table.csv", "fig_tracking.png", "fig_estimation.png"):
        assert (tmp_path / name).stat().st_size > 0
    ok = rows["status"] == "converged"
    cfg = rows["config"]
    # the non-adaptive estimate never moves: its SSE_k is the initial deviation of the grid
    na = cfg == "nonadaptive"
    np.testing.assert_allclose(rows["sse_k"][na], 100 * np.abs(rows["k_dev"][na] - 1), rtol=1e-12)
    assert np.all(ok[cfg != "nonadaptive"])
    assert np.all(rows["sse_a"][ok & (cfg == "aas")] < 1e-3)  # (3.17): deadbeat and predictor share the AAS
    for c in ("esm", "exact"):
        sel = ok & (cfg == c)
        assert np.all(rows["sse_k"][sel] < 1e-3) and np.all(rows["sse_d"][sel] < 1e-3)
    assert np.all(rows["sse_a"][ok & (cfg == "exact")] < 1e-3)
    # the non-adaptive tracking error of the smoke grid, expected from the full study
    # (benchmarks/results/study_full_slip: 2.65 +- 1.8 % over k_dev, d_dev on 9 points in
    # [0.8, 1.2]; thesis Table 3.2 6.56 +- 4.6 %): to first order SSE_a grows with |dev - 1|,
    # which is 0.2 on every smoke run and 0.111 on average over the full grid, so
    # 2.65 * 0.2 / 0.111 = 4.8 %; +-25 % for the smoke grid's coarse z*, k (4.42 % measured)
    assert 3.6 < np.mean(rows["sse_a"][na]) < 6.0


@pytest.mark.parametrize("model,config", [("slip", "aas"), ("slip", "esm"), ("slip", "exact"),
                                          ("tdslip", "nonadaptive"), ("tdslip", "aas")])
def test_engine_equals_simulate(model, config, request):
    """Lock-step batched runs end where simulate() with AdaptiveController ends."""
    m = request.getfixturevalue(model)  # the session's Slip() / TdSlip(): built once, not per case
    r = m.ranges
    rng = np.random.default_rng(5)
    n = 3
    params = np.column_stack([rng.uniform(*r["z"], n), rng.uniform(*r["ydot"], n), rng.uniform(*r["k"], n),
                              rng.uniform(*r["d"], n), rng.uniform(0.8, 1.2, n), rng.uniform(0.8, 1.2, n)])
    out = run_chunk(ChunkTask(model, config, 0, np.arange(n), params, width=2, compiled=False, max_strides=60))
    for i in range(n):
        goal, p = params[i, :2], params[i, 2:4]
        ctl = AdaptiveController.from_config(config, m, p * params[i, 4:6], compiled=False)
        plant = plant_from_model(m, p, steps=16)
        res = simulate(ctl, plant, goal, goal, 60,
                       stop=lambda s: bool(is_steady(s.X[-2], s.X[-1], s.p_hat[-2], s.p_hat[-1])))
        sse = res.sse()
        assert out["strides"][i] == res.n_strides
        for key in ("sse_a", "sse_k", "sse_d"):
            assert out[key][i] == pytest.approx(sse[key], rel=1e-6, abs=1e-9)


#: the killed child: after KILL_AFTER chunks are recorded it writes the next chunk's rows to
#: runs.csv but not its key to done.txt (the window between the two writes of
#: _append_chunk) and SIGKILLs itself -- the worst moment for a kill, reached on every run
#: instead of by polling the folder and hoping to land in it
KILL_AFTER = 3
_KILLED_CHILD = """
import os, signal
import slipcas.control.studies.montecarlo as study
real, calls = study._append_chunk, []
def append_then_die(out, task, res):
    calls.append(task.chunk)
    if len(calls) <= {n}:
        return real(out, task, res)
    study.DONE = "not-done.txt"  # rows reach runs.csv, the key does not reach done.txt
    real(out, task, res)
    os.kill(os.getpid(), signal.SIGKILL)
study._append_chunk = append_then_die
study.run_study('slip', {tiny!r}, configs=['nonadaptive', 'aas'], out={out!r}, jobs=1, chunk_size=4,
                compiled=False, progress=False, figures=False)
"""


def test_resume_after_kill_gives_the_same_table(tmp_path):
    ref = run_study("slip", TINY, configs=["nonadaptive", "aas"], out=tmp_path / "ref", jobs=1, chunk_size=4,
                    compiled=False, progress=False, figures=False)
    out = tmp_path / "killed"
    code = _KILLED_CHILD.format(n=KILL_AFTER, tiny=TINY, out=str(out))
    proc = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, SLIPCAS_NO_COMPILE="1"),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stdout + proc.stderr
    done = out / "done.txt"
    n_before = len(done.read_text().splitlines())  # one "config:chunk checksum" line per chunk
    assert n_before == KILL_AFTER, "the run was not interrupted part way"
    with open(out / "runs.csv") as fh:  # the orphan chunk's rows are there, its key is not
        assert sum(1 for _ in fh) == 1 + 4 * (KILL_AFTER + 1)
    res = run_study("slip", TINY, configs=["nonadaptive", "aas"], out=out, jobs=1, chunk_size=4,
                    compiled=False, progress=False, figures=False)
    assert res.runs_done == 2 * 32 - 4 * n_before  # only the unfinished chunks ran again
    assert _rows(out / "runs.csv") == _rows(tmp_path / "ref" / "runs.csv")
    assert res.text == ref.text


def test_same_seed_same_results(tmp_path):
    kw = dict(configs=["aas"], jobs=1, compiled=False, progress=False, figures=False, sample=6)
    a = run_study("tdslip", "small", out=tmp_path / "a", seed=7, **kw)
    b = run_study("tdslip", "small", out=tmp_path / "b", seed=7, **kw)
    c = run_study("tdslip", "small", out=tmp_path / "c", seed=8, **kw)
    assert _rows(a.out / "runs.csv") == _rows(b.out / "runs.csv")
    assert set(a.rows["index"]) != set(c.rows["index"])
    assert len(a.rows["index"]) == 6 and np.all(a.rows["index"] < 2025)


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="config"):
        run_study("slip", "smoke", configs=["nope"], out=tmp_path)
    with pytest.raises(ValueError, match="size"):
        run_study("slip", "huge", out=tmp_path)
    from slipcas.cli import main

    assert main(["study", "--model", "slip", "--jobs", "0", "--out", str(tmp_path)]) == 2


@pytest.mark.slow  # a real cluster does this in the default set (tests/test_cluster.py)
def test_dask_local_cluster_equals_local(tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed (optional extra)")
    kw = dict(configs=["nonadaptive", "aas"], chunk_size=8, compiled=False, progress=False, figures=False)
    local = run_study("slip", TINY, out=tmp_path / "local", jobs=1, **kw)
    try:
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           dashboard_address=None)
    except (OSError, TimeoutError) as e:  # the machine forbids local sockets: not our code
        pytest.skip(f"cannot start a Dask LocalCluster here: {e}")
    with cluster, distributed.Client(cluster) as client:
        remote = run_study("slip", TINY, out=tmp_path / "dask", executor=client.get_executor(), **kw)
    assert _rows(remote.out / "runs.csv") == _rows(local.out / "runs.csv")
    assert remote.text == local.text


class _FailingDeadbeat:
    """A deadbeat whose every solve raises ``exc`` (the engine's fallback path)."""

    n = 3

    def __init__(self, exc):
        self.exc = exc

    def solve(self, *args, **kwargs):
        raise self.exc


@pytest.mark.parametrize("exc, why", [
    ("infeasible", "controller failed: InfeasibleGoal"),
    (ValueError("bad"), "controller failed: ValueError"),
])
def test_engine_fallback_reports_a_controller_failure(exc, why):
    """A run whose controller fails (no reachable apex to fall back on) ends with that
    reason, in the shape every other fallback result has (the TD-SLIP grid has one)."""
    from slipcas.control.deadbeat.solver import InfeasibleGoal
    from slipcas.control.studies.engine import _fallback_control

    if exc == "infeasible":
        exc = InfeasibleGoal("no valid stride found", np.array([0.3, 1.5]))
    out = _fallback_control(_FailingDeadbeat(exc), np.array([0.3, 1.5]), np.array([0.3, 1.5]),
                            np.array([5000.0, 8.0]), np.full(3, np.nan), np.full((3, 3), np.nan))
    u, infeasible, failure, command, B = out
    assert u is None and not infeasible and failure.startswith(why)


def _assert_same_rows(a, b):
    assert list(a) == list(b)
    for name in a:
        assert a[name].dtype.kind == b[name].dtype.kind, name
        if a[name].dtype.kind in "fi":
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
        else:
            assert list(a[name]) == list(b[name]), name


def test_rows_in_memory_equal_the_rows_read_back(tmp_path):
    """The table of a study computed in one call is made from the chunks' results in memory
    (rows_of_chunks): the same columns, types and values as runs.csv read back, also for a
    run with no stride (NaN SSEs), a non-finite value (written empty: NaN) and chunks
    arriving out of order."""
    from slipcas.control.studies.engine import ChunkTask
    from slipcas.control.studies.montecarlo import _append_chunk, rows_of_chunks

    res = run_study("slip", "smoke", out=tmp_path / "s", jobs=1, compiled=False, progress=False, figures=False)
    _assert_same_rows(res.rows, read_runs(tmp_path / "s" / "runs.csv"))
    params = np.array([[0.3, 1.5, 3000.0, 10.0, 0.9, 1.1], [0.31, 1.4, 2500.0, 8.0, 1.2, 0.8]])
    chunks = []
    for chunk, config in ((1, "exact"), (0, "aas")):
        task = ChunkTask("slip", config, chunk, np.array([7 - chunk, 3 - chunk]), params)
        r = {"index": task.index, "status": ["converged", "fall: no liftoff"],
             "sse_a": np.array([0.123456789012345678, np.nan]), "sse_k": np.array([np.inf, np.nan]),
             "sse_d": np.array([1e-300, np.nan]), "z": np.array([0.3, -np.inf]), "ydot": np.array([1.5, 2.0]),
             "k_hat": np.array([3000.1, 2500.0]), "d_hat": np.array([10.0, 8.0]), "strides": np.array([12, 0]),
             "infeasible": np.array([1, 0]), "damped": np.array([0, 2]), "skipped": np.array([3, 0])}
        chunks.append((task, r))
    out = tmp_path / "m"
    out.mkdir()
    (out / "runs.csv").write_text(",".join(COLUMNS) + "\n")
    for task, r in chunks:
        _append_chunk(out, task, r)
    _assert_same_rows(rows_of_chunks(chunks), read_runs(out / "runs.csv"))
