"""The study's output folder (issue 12, point 4): one study per folder (a lock held by a
real second process), resume checks runs.csv against done.txt and recomputes what is
missing (deleted, truncated, duplicated rows), a killed worker is one line with the
command that resumes.

Each check compares a disturbed-then-resumed folder with an undisturbed run of the same
study, row by row: the property is that resuming never loses, invents or doubles a run.
"""
from __future__ import annotations

import csv
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import slipcas.control.studies.montecarlo as study_mod
from slipcas.cli import main
from slipcas.control.studies.montecarlo import StudyFolderBusy, run_study

SIZE = (2, 1, 2, 1, 1, 1)  # 4 runs
KW = dict(configs=["nonadaptive"], jobs=1, chunk_size=2, compiled=False, progress=False, figures=False)


def _rows(path: Path) -> list:
    with open(path, newline="") as fh:
        return sorted(tuple(r) for r in csv.reader(fh))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    res = run_study("slip", SIZE, out=out, **KW)
    assert res.runs_done == 4
    return out


def _fresh(tmp_path, reference) -> Path:
    out = tmp_path / "s"
    res = run_study("slip", SIZE, out=out, **KW)
    assert res.runs_done == 4
    assert _rows(out / "runs.csv") == _rows(reference / "runs.csv")
    return out


def test_deleted_runs_csv_is_recomputed(tmp_path, reference):
    out = _fresh(tmp_path, reference)
    (out / "runs.csv").unlink()
    res = run_study("slip", SIZE, out=out, **KW)
    assert res.runs_done == 4  # a196c83: 0, and an empty table ("0 / 0")
    assert _rows(out / "runs.csv") == _rows(reference / "runs.csv")
    assert "2 / 2" in res.text or "4 / 4" in res.text


def test_truncated_last_line_recomputes_its_chunk_only(tmp_path, reference):
    out = _fresh(tmp_path, reference)
    text = (out / "runs.csv").read_text()
    (out / "runs.csv").write_text(text[:-7])  # the last row cut short, no newline
    res = run_study("slip", SIZE, out=out, **KW)
    assert res.runs_done == 2  # one chunk of two runs
    assert _rows(out / "runs.csv") == _rows(reference / "runs.csv")


def test_duplicated_and_foreign_rows_are_dropped(tmp_path, reference):
    out = _fresh(tmp_path, reference)
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    bogus = lines[1].split(",")
    bogus[1] = "999"  # a run that is not in its chunk
    (out / "runs.csv").write_text("".join(lines + lines[1:3] + [",".join(bogus)]))
    res = run_study("slip", SIZE, out=out, **KW)
    assert res.runs_done == 0
    assert _rows(out / "runs.csv") == _rows(reference / "runs.csv")
    assert len(res.rows["index"]) == 4


def test_truncated_done_marker_and_missing_rows(tmp_path, reference):
    out = _fresh(tmp_path, reference)
    lines = (out / "runs.csv").read_text().splitlines(keepends=True)
    (out / "runs.csv").write_text("".join(lines[:2]))  # header and one row of one chunk
    (out / "done.txt").write_text((out / "done.txt").read_text()[:-2])  # last marker cut short
    res = run_study("slip", SIZE, out=out, **KW)
    assert res.runs_done == 4
    assert _rows(out / "runs.csv") == _rows(reference / "runs.csv")


@pytest.mark.parametrize("column,value", [("sse_a", "999999"), ("k_hat", "1.5"), ("status", "converged ")])
def test_an_edited_value_is_detected_and_recomputed(tmp_path, reference, column, value):
    """Issue 28, item 13: one edited cell (sse_a set to 999999 gave "SSE_a 3.34e+03 +-
    5.8e+04" without a word): the resumed study names the edited chunk, recomputes it and
    its table equals the undisturbed one."""
    out = _fresh(tmp_path, reference)
    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    j = rows[0].index(column)
    assert rows[1][j] != value
    rows[1][j] = value
    with open(out / "runs.csv", "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    with pytest.warns(study_mod.StudyRowsEdited, match=r"runs\.csv.*edited") as rec:
        res = run_study("slip", SIZE, out=out, **KW)
    assert f"{rows[1][0]}:{rows[1][2]}" in str(rec[0].message)
    assert res.runs_done == 2  # the edited chunk only
    assert _rows(out / "runs.csv") == _rows(reference / "runs.csv")
    assert "edited" in res.text
    ref = run_study("slip", SIZE, out=reference, **KW)  # resumed, nothing to do
    assert ref.text in res.text


def test_done_markers_without_checksums_are_recomputed(tmp_path, reference):
    """A done.txt line without its rows' checksum (hand-written, or an older slipcas)
    cannot vouch for the rows: its chunk is computed again."""
    out = _fresh(tmp_path, reference)
    keys = [ln.split()[0] for ln in (out / "done.txt").read_text().splitlines()]
    (out / "done.txt").write_text("".join(k + "\n" for k in keys))
    with pytest.warns(study_mod.StudyRowsEdited):
        res = run_study("slip", SIZE, out=out, **KW)
    assert res.runs_done == 4
    assert _rows(out / "runs.csv") == _rows(reference / "runs.csv")


def _hold_lock(folder: Path) -> subprocess.Popen:
    """A second real process holding the folder's lock through run_study's own locking."""
    code = ("import sys\nfrom pathlib import Path\nfrom slipcas.control.studies.montecarlo import _lock\n"
            "fh = _lock(Path(sys.argv[1]))\nprint('locked', flush=True)\nsys.stdin.read()\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(folder)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_second_study_on_a_locked_folder_stops_at_once(tmp_path, capsys):
    out = tmp_path / "busy"
    out.mkdir()
    holder = _hold_lock(out)
    try:
        before = sorted(p.name for p in out.iterdir())
        with pytest.raises(StudyFolderBusy, match="another study is running"):
            run_study("slip", SIZE, out=out, **KW)
        t0 = time.perf_counter()
        code = main(["study", "--model", "slip", "--size", "smoke", "--configs", "nonadaptive", "--jobs", "1",
                     "--out", str(out), "--quiet", "--no-figures"])
        stopped_after = time.perf_counter() - t0
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "Traceback" not in err[0]
        assert "another study is running" in err[0]
        assert sorted(p.name for p in out.iterdir()) == before  # nothing written
        print(f"second study stopped after {stopped_after:.3f} s")
    finally:
        holder.send_signal(signal.SIGKILL)  # a killed holder releases the lock
        holder.wait()
    res = run_study("slip", SIZE, out=out, **KW)
    assert res.runs_done == 4


def _die_on_chunk_1(task):
    """Stands in for run_chunk in forked pool workers: the worker of chunk 1 is killed."""
    from slipcas.control.studies.engine import run_chunk

    if task.chunk == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return run_chunk(task)


@pytest.mark.skipif(sys.platform != "linux", reason="needs fork (forked workers see the patched run_chunk)")
def test_killed_worker_is_one_line_with_the_resume_command(tmp_path, capsys, monkeypatch):
    import multiprocessing

    if multiprocessing.get_start_method(allow_none=True) not in (None, "fork"):
        pytest.skip("pool workers are not forked")
    out = tmp_path / "died"
    monkeypatch.setattr(study_mod, "run_chunk", _die_on_chunk_1)
    code = main(["study", "--model", "slip", "--size", "smoke", "--configs", "nonadaptive", "--jobs", "2",
                 "--chunk-size", "8", "--out", str(out), "--quiet", "--no-figures", "--no-compile"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert len(err) == 1 and "Traceback" not in err[0] and "BrokenProcessPool" not in err[0]
    assert "worker process died" in err[0] and "resume with: " in err[0]
    command = err[0].split("resume with: ")[1]
    argv = shlex.split(command)
    assert argv[:2] == ["slipcas", "study"] and "--chunk-size" in argv
    monkeypatch.undo()
    assert main(argv[1:] + ["--jobs", "1", "--quiet", "--no-figures", "--no-compile"]) == 0
    rows = _rows(out / "runs.csv")
    assert len(rows) == 1 + 16 and len({r[:2] for r in rows}) == 17  # every run once


@pytest.mark.slow
def test_two_cli_studies_at_once_one_stops(tmp_path):
    """The issue's reproduction: two `slipcas study --size smoke --out SAME` at once
    (a196c83: both exit 0, 128 rows for a 64-run grid)."""
    out = tmp_path / "same"
    cmd = [sys.executable, "-m", "slipcas", "study", "--model", "slip", "--size", "smoke", "--jobs", "1",
           "--out", str(out), "--quiet", "--no-figures"]
    a = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (out / "study.json").exists() and time.time() < deadline:
        time.sleep(0.02)
    b = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    a_out, a_err = a.communicate(timeout=300)
    assert a.returncode == 0, a_err
    assert b.returncode == 2 and "another study is running" in b.stderr and "Traceback" not in b.stderr
    with open(out / "runs.csv", newline="") as fh:
        assert len(list(csv.reader(fh))) == 1 + 64
