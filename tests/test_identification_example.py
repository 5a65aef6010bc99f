"""The example script runs headless, checks its own result and writes a PNG."""
import os
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "identify_hops.py"


def test_example_runs(tmp_path):
    out = tmp_path / "hops.png"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(EXAMPLE), str(out)], capture_output=True,
                          text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "OK" in proc.stdout.splitlines()[-1]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
