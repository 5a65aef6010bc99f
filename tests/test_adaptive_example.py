"""The adaptive example script runs headless, checks its own result and writes a PNG."""
import os
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "adaptive_custom_plant.py"


def test_adaptive_example_runs(tmp_path):
    out = tmp_path / "adaptive.png"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(EXAMPLE), str(out)], capture_output=True,
                          text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.splitlines()[-1] == "OK"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
