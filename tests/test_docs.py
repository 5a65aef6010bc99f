"""The documentation site builds without a single warning, the repository points nowhere
outside itself, and the sign the conventions page states for the hip torque is the sign
the dynamics have.

The fast build skips running the examples (``-D plot_gallery=0``); the slow one runs them
as the published site does (``python -m pytest -m slow tests/test_docs.py``).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _sphinx_build(out: Path, *extra: str, env_extra: dict | None = None) -> subprocess.CompletedProcess:
    for module in ("sphinx", "numpydoc", "sphinx_gallery"):
        __import__(module)  # a missing docs dependency fails here, with its name
    env = {**os.environ, "MPLBACKEND": "Agg", **(env_extra or {})}
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", *extra,
           str(DOCS), str(out)]
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)


def _assert_clean(proc: subprocess.CompletedProcess) -> None:
    log = proc.stdout + proc.stderr
    warnings = [line for line in log.splitlines() if re.search(r"WARNING|ERROR|CRITICAL", line)]
    assert proc.returncode == 0 and not warnings, (
        f"sphinx-build exited {proc.returncode} with {len(warnings)} warnings:\n" + "\n".join(warnings[:40])
        + ("" if warnings else log[-3000:]))


def test_docs_build_without_warnings(tmp_path):
    proc = _sphinx_build(tmp_path / "html", "-D", "plot_gallery=0")
    _assert_clean(proc)
    for page in ("index", "conventions", "firmware", "design", "performance", "api",
                 "guide/index", "auto_examples/index", "api/slipcas.control.deadbeat.Deadbeat"):
        assert (tmp_path / "html" / f"{page}.html").is_file(), page
    # the figures of the conventions page are drawn at build time and embedded
    for png in ("geometry.png", "stride.png", "torque_ramp.png", "architecture.png",
                "identification_overview.png"):
        assert (tmp_path / "html" / "_images" / png).stat().st_size > 10_000, png
    # the firmware page answers the four questions of a firmware author
    firmware = (tmp_path / "html" / "firmware.html").read_text(encoding="utf-8")
    for question in ("Which way does", "What is the sign of", "When does the torque ramp start",
                     "What does the firmware do on the fallback control"):
        assert question in firmware, question
    for code in ("SLIPCAS_MAP_OUTSIDE_APPROXIMATION", "SLIPCAS_DEADBEAT_LIMITS",
                 "SLIPCAS_UPDATE_SKIP_JACOBIAN", "SLIPCAS_HOP_INVALID", "SLIPCAS_EVAL_FAILED"):
        assert code in firmware, code


@pytest.mark.slow
def test_docs_build_with_gallery_without_warnings(tmp_path):
    """The published build: every example in examples/ runs (headless) and must succeed."""
    proc = _sphinx_build(tmp_path / "html", env_extra={"SLIPCAS_DOCS_RUN_ALL_EXAMPLES": "1"})
    _assert_clean(proc)
    examples = sorted(p.stem for p in (ROOT / "examples").glob("*.py"))
    for name in examples:
        page = (tmp_path / "html" / "auto_examples" / f"{name}.html").read_text(encoding="utf-8")
        assert f"sphx_glr_{name}_001.png" in page, f"{name}: no figure on its gallery page"


def test_firmware_page_lists_every_status_code():
    """Every status the Python enums (and so the generated C) can return is on the page."""
    from slipcas import Status
    from slipcas.control.deadbeat import DeadbeatStatus
    from slipcas.control.update_law import UpdateStatus

    text = (DOCS / "firmware.rst").read_text(encoding="utf-8")
    for prefix, enum in (("MAP", Status), ("DEADBEAT", DeadbeatStatus), ("UPDATE", UpdateStatus)):
        for member in enum:
            assert f"SLIPCAS_{prefix}_{member.name}``" in text, f"{prefix} {member.name} not documented"
            row = re.search(rf"\* - (\d+)\n\s+- ``SLIPCAS_{prefix}_{member.name}``", text)
            assert row and int(row.group(1)) == member.value, f"{prefix} {member.name}: wrong code"


# ------------------------------------------------------------------ links out of the repository
#: text that points outside the repository: the shared folder of the development machines,
#: absolute paths of a machine, and web addresses (the repository must stand on its own)
OUTSIDE = re.compile(r"\.\./shared|\bshared/(?:CONVENTIONS|seeds)|(?<![\w.])/(?:work|root|home)/|https?://")
#: files that still point outside, to be mended (the package docstring names the shared
#: conventions file)
TEXT_SUFFIXES = {".py", ".md", ".rst", ".txt", ".toml", ".cfg", ".ini", ".c", ".h", ".csv", ".json", ".yml",
                 ".yaml", ""}


def _repository_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    files = []
    for name in sorted(set(out.split())):
        path = ROOT / name
        if path.suffix in TEXT_SUFFIXES and path.is_file() and name != "tests/test_docs.py":
            files.append(name)
    return files


_MD_LINK = re.compile(r"\]\(([^)\s]+)\)")
_RST_LINK = re.compile(r"`[^`<]*<([^>`]+)>`_|^\s*\.\. (?:image|figure|include|literalinclude)::\s*(\S+)",
                       re.MULTILINE)


def _outside_references(name: str) -> list[str]:
    path = ROOT / name
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return []
    found = [f"{name}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}" for m in OUTSIDE.finditer(text)]
    # relative links of Markdown and reST files must resolve inside the repository
    targets = []
    if path.suffix == ".md":
        targets = _MD_LINK.findall(text)
    elif path.suffix == ".rst":
        targets = [a or b for a, b in _RST_LINK.findall(text)]
    for target in targets:
        target = target.split("#", 1)[0]
        if not target or re.match(r"^[a-z]+:", target):
            continue
        resolved = (path.parent / target).resolve()
        if ROOT not in resolved.parents and resolved != ROOT:
            found.append(f"{name}: link {target} leaves the repository")
    return found


def test_no_reference_points_outside_the_repository():
    files = _repository_files()
    assert len(files) > 50
    found = [hit for f in files for hit in _outside_references(f)]
    assert not found, "references outside the repository:\n" + "\n".join(found)


def test_readme_is_short_starts_with_the_two_commands_and_links_inside():
    """README.md: at most 200 lines, the two commands verbatim before any other code, and
    every Markdown link names a file or folder of the repository."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    commands = ('python -m pip install -e . && slipcas demo --out slipcas-demo',
                'python -m pip install -e ".[test,dask]" && python -m pytest -m "not slow" -q')
    first_block = text.split("```")[1]
    for command in commands:
        assert command in first_block.splitlines(), command
    links = [t.split("#", 1)[0] for t in _MD_LINK.findall(text)]
    assert links and all((ROOT / t).exists() for t in links), [t for t in links if not (ROOT / t).exists()]
    # the documentation pages README links to are the ones the docs build
    for page in ("docs/guide/identification.rst", "docs/guide/errors.rst", "docs/guide/limits.rst"):
        assert page in links, page


# ------------------------------------------------------------------ what the conventions page says
def test_positive_torque_pushes_forward():
    """docs/conventions.rst: a positive hip torque accelerates theta, pushes the hip forward
    and adds forward speed; theta_td < 0 puts the toe ahead of the hip. Checked on the
    scipy reference (Cartesian Newton's law, no shared code with the maps)."""
    import slipcas
    from slipcas.reference import reference_stride

    model = slipcas.TdSlip()
    X, p, theta_td, t_f = [0.30, 1.5], [4800.0, 9.0], -0.3, 0.06
    runs = {tau0: reference_stride(model, X, [theta_td, tau0, t_f], p, dense=True)
            for tau0 in (-3.0, 0.0, 3.0)}
    speeds = [runs[t].X_next[1] for t in (-3.0, 0.0, 3.0)]
    assert speeds[0] < speeds[1] - 0.1 and speeds[2] > speeds[1] + 0.1, speeds
    assert runs[3.0].W_hip > 0.3 and runs[-3.0].W_hip < -0.3 and runs[0.0].W_hip == 0.0
    # the numbers quoted on the page
    np.testing.assert_allclose(speeds, [1.232, 1.392, 1.546], atol=1e-3)
    np.testing.assert_allclose([runs[-3.0].W_hip, runs[3.0].W_hip], [-0.50, 0.56], atol=6e-3)
    # the toe is ahead of the hip at touchdown and theta grows through stance
    st = runs[0.0].stance  # hip relative to the toe
    theta = np.arctan2(st["y"], st["z"])
    assert st["y"][0] < 0 and theta[0] == pytest.approx(theta_td, abs=1e-9)
    assert np.all(np.diff(theta) >= 0) and theta[-1] > 0.2  # pieces meet at repeated nodes
