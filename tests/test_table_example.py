"""The TD-SLIP table example runs headless and passes its own check."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_tdslip_table_example_runs_headless(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "tdslip_deadbeat_table.py"), "--out", str(tmp_path)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "check passed" in r.stdout
    for name in ("tdslip_table.csv", "tdslip_table.npz", "tdslip_table.png"):
        assert (tmp_path / name).stat().st_size > 0
