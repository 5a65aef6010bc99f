"""Compiled-cache failures on the command line (issue 28, item 11): a full disk under the
cache and a cache path under a file each give ONE line naming SLIPCAS_CACHE (the full disk
also the free space), exit code 1, no traceback, and never blame ``--out``.

The full disk is a real 64 KiB tmpfs where mounting is allowed (root); everywhere else
(CI without root) the same failure is simulated by making the write of the generated C
raise ENOSPC, which is the call that fails first on a full disk."""
from __future__ import annotations

import errno
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from slipcas.cli import main

pytestmark = pytest.mark.skipif(
    not any(__import__("shutil").which(c) for c in ("cc", "gcc")), reason="needs a C compiler"
)

# an approximate-map fixed point with compiled C: builds a small library on first use
ARGV = ["analyze", "fixed-point", "--model", "slip", "--map", "approx", "--backend", "c"]


def _one_line(capsys):
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("slipcas: compiling")]
    assert "Traceback" not in err
    assert len(lines) == 1, lines
    return lines[0]


def _mount(where: Path, size: str) -> bool:
    where.mkdir()
    if os.geteuid() != 0:
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size},mode=0700", "tmpfs", str(where)],
                       capture_output=True)
    return r.returncode == 0


def _check_full(line, folder):
    assert "SLIPCAS_CACHE" in line and str(folder) in line, line
    assert "full" in line and "free" in line, line
    assert "--out" not in line


def test_full_disk_under_the_cache_tmpfs(tmp_path, monkeypatch, capsys):
    mnt = tmp_path / "tiny"
    if not _mount(mnt, "64k"):
        pytest.skip("cannot mount a tmpfs here; test_full_disk_under_the_cache_simulated covers it")
    try:
        (mnt / "filler").write_bytes(b"\0" * 40_000)  # what is left cannot hold the C source
        monkeypatch.setenv("SLIPCAS_CACHE", str(mnt / "libs"))
        monkeypatch.chdir(tmp_path)
        assert main(ARGV) == 1
        _check_full(_one_line(capsys), mnt / "libs")
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_full_disk_under_the_cache_simulated(tmp_path, monkeypatch, capsys):
    import slipcas.backends.compiled as compiled

    real_open = open

    class Full(io.StringIO):
        def write(self, s):
            raise OSError(errno.ENOSPC, "No space left on device")

    def full_open(path, mode="r", *a, **k):
        if "w" in mode and str(path).endswith(".c"):
            return Full()
        return real_open(path, mode, *a, **k)

    monkeypatch.setattr(compiled, "open", full_open, raising=False)
    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / "libs"))
    monkeypatch.chdir(tmp_path)
    assert main(ARGV) == 1
    _check_full(_one_line(capsys), tmp_path / "libs")


@pytest.mark.parametrize("under", ["afile/libs", "afile"])
def test_cache_under_a_file_names_slipcas_cache_not_out(tmp_path, monkeypatch, capsys, under):
    (tmp_path / "afile").write_text("a file where a folder is expected\n")
    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / under))
    monkeypatch.chdir(tmp_path)
    assert main(ARGV) == 1
    line = _one_line(capsys)
    assert "SLIPCAS_CACHE" in line and str(tmp_path / under) in line and "--out" not in line, line
    assert "is a file" in line or "not a folder" in line, line


def test_viability_with_its_cache_under_a_file_blames_the_cache(tmp_path):
    """Through the real interpreter, a command with --out on compiled C (a study said
    'cannot write into OUT: File exists' here)."""
    (tmp_path / "afile").write_text("x\n")
    code = "import sys\nfrom slipcas.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    env = dict(os.environ, SLIPCAS_CACHE=str(tmp_path / "afile" / "libs"), MPLBACKEND="Agg",
               SLIPCAS_NO_COMPILE="0")
    r = subprocess.run([sys.executable, "-c", code, "analyze", "viability", "--model", "slip",
                        "--energy", "25", "--z", "1.0", "2.0", "3", "--theta", "-0.5", "-0.1", "3",
                        "--out", str(tmp_path / "s2")],
                       capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "SLIPCAS_CACHE" in lines[0] and "--out" not in lines[0], lines
