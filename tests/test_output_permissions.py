"""Output files get the user's umask; the compiled cache stays private (issue 28, item 9).

The table and the demo wrote 0600 files (a temporary file from ``mkstemp`` moved into
place keeps its private mode), so a lab's shared results folder held files nobody else
could read. Every writer that stages through a temporary file now gives the final file
``0666 & ~umask``, like ``open()`` would; the compiled-library cache is created 0700
whatever the umask, because loading a library runs its code."""
from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from slipcas.cli import main


@pytest.fixture(params=[0o022, 0o002, 0o077])
def umask(request):
    old = os.umask(request.param)
    yield request.param
    os.umask(old)


def _mode(p) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


def test_table_outputs_follow_the_umask(tmp_path, umask, capsys):
    out = tmp_path / "t.csv"
    code = main(["table", "--model", "slip", "--z", "1.4", "1.6", "2", "--ydot", "1.5", "2", "2",
                 "--z-goal", "1.5", "1.5", "1", "--ydot-goal", "2", "2", "1", "--map", "approx",
                 "--out", str(out), "--plot", str(tmp_path / "t.png"), "--quiet"])
    assert code == 0, capsys.readouterr().err
    for p in (out, out.with_suffix(".npz"), tmp_path / "t.png"):
        assert _mode(p) == 0o666 & ~umask, (p.name, oct(_mode(p)))


def test_staged_and_replacing_follow_the_umask(tmp_path, umask):
    from slipcas.atomic import replacing
    from slipcas.cli._common import staged

    with staged(tmp_path / "a.csv", tmp_path / "b.json") as (ta, tb):
        Path(ta).write_text("x\n")
        Path(tb).write_text("{}\n")
    with replacing(tmp_path / "c.png") as tc:
        Path(tc).write_bytes(b"png")
    for name in ("a.csv", "b.json", "c.png"):
        assert _mode(tmp_path / name) == 0o666 & ~umask, name


def test_identify_json_follows_the_umask(tmp_path, monkeypatch, umask, capsys):
    """identify's own staging of --json (the fit itself is replaced: only the writing is tested)."""
    from slipcas.cli.identify import _write_outputs

    class Res:
        def to_json(self, path):
            Path(path).write_text("{}\n")

    written: list = []
    assert _write_outputs(Res(), None, str(tmp_path / "fit.json"), 0, written) == 0
    assert written == [str(tmp_path / "fit.json")]
    assert _mode(tmp_path / "fit.json") == 0o666 & ~umask


@pytest.mark.parametrize("mask", [0o000, 0o022])
def test_compiled_cache_stays_private_under_any_umask(tmp_path, monkeypatch, mask):
    from slipcas.backends.compiled import cache_dir

    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / "deep" / "libs"))
    old = os.umask(mask)
    try:
        folder = cache_dir()
    finally:
        os.umask(old)
    assert _mode(folder) == 0o700
