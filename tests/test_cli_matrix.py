"""Every subcommand x each class of bad argument (issue 12, point 7): exit code 2, no
traceback, ONE line on stderr naming the argument, nothing written, no work started.

The classes: missing (a required argument or an option's value), negative, zero, inf,
NaN, nonexistent path, folder given for a file, file given for a folder, unwritable
folder, unknown choice, bad extension. A class that a subcommand has no argument for is
left out of its rows (e.g. ``demo`` takes no number; ``study`` no file).

"Unwritable folder": the tests run as root, and root writes into a folder with mode 0555
anyway, so a chmod'ed folder proves nothing. Instead: a FILE where a folder is expected
(``afile.txt/x.png``), a path under a folder that does not exist, and a read-only tmpfs
mount (skipped where mounting is not allowed). Writability is checked by trying
(creating and removing a temporary file), which is what catches these.

"No work started": the functions that do the work (sampling, building a table, running
a study or scenario, fitting, code generation) are replaced by a trap that fails the
test if called. Most rows run in-process through :func:`slipcas.cli.main`; two
subprocess rows prove the real exit code and that no casadi import happened.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from slipcas.cli import main

# (subcommand, class, argv after the subcommand, text the error line must contain)
CASES = [
    # accuracy
    ("accuracy", "missing", ["--samples"], "--samples"),
    ("accuracy", "negative", ["--samples", "-5"], "--samples"),
    ("accuracy", "zero", ["--samples", "0"], "--samples"),
    ("accuracy", "inf", ["--samples", "inf"], "--samples"),
    ("accuracy", "nan", ["--samples", "nan"], "--samples"),
    ("accuracy", "nonexistent path", ["--out", "nodir/x.png"], "--out"),
    ("accuracy", "folder for file", ["--out", "adir"], "--out"),
    ("accuracy", "file for folder", ["--out", "afile.txt/x.png"], "--out"),
    ("accuracy", "unknown choice", ["--variant", "bogus"], "--variant"),
    ("accuracy", "unknown choice", ["--model", "bogus"], "--model"),
    ("accuracy", "bad extension", ["--out", "x.xyz"], "--out"),
    ("accuracy", "negative", ["--seed", "-1"], "--seed"),
    # table
    ("table", "missing", [], "--model"),
    ("table", "missing", ["--model", "slip", "--z", "1.3", "1.7"], "--z"),
    ("table", "negative", ["--model", "slip", "--k", "-1"], "--k"),
    ("table", "negative", ["--model", "slip", "--z", "-1", "1.7", "3"], "--z"),
    ("table", "zero", ["--model", "slip", "--z", "1.3", "1.7", "0"], "--z"),
    ("table", "zero", ["--model", "slip", "--mass", "0"], "--mass"),
    ("table", "inf", ["--model", "slip", "--z", "1.3", "1.7", "inf"], "--z"),
    ("table", "nan", ["--model", "slip", "--d", "nan"], "--d"),
    ("table", "nan", ["--model", "tdslip", "--tau-max", "nan"], "--tau-max"),
    ("table", "nonexistent path", ["--model", "slip", "--out", "nodir/t.csv"], "--out"),
    ("table", "folder for file", ["--model", "slip", "--plot", "adir"], "--plot"),
    ("table", "folder for file", ["--model", "slip", "--out", "adir"], "--out"),
    ("table", "file for folder", ["--model", "slip", "--out", "afile.txt/t.csv"], "--out"),
    ("table", "unknown choice", ["--model", "slip", "--map", "bogus"], "--map"),
    ("table", "bad extension", ["--model", "slip", "--plot", "p.xyz"], "--plot"),
    ("table", "bad extension", ["--model", "slip", "--out", "t.xyz"], "--out"),
    # study
    ("study", "missing", [], "--model"),
    ("study", "negative", ["--model", "slip", "--jobs", "-1"], "--jobs"),
    ("study", "zero", ["--model", "slip", "--max-strides", "0"], "--max-strides"),
    ("study", "inf", ["--model", "slip", "--sample", "inf"], "--sample"),
    ("study", "nan", ["--model", "slip", "--chunk-size", "nan"], "--chunk-size"),
    ("study", "file for folder", ["--model", "slip", "--out", "afile.txt"], "--out"),
    ("study", "file for folder", ["--model", "slip", "--out", "afile.txt/sub"], "--out"),
    ("study", "unknown choice", ["--model", "slip", "--size", "huge"], "--size"),
    ("study", "unknown choice", ["--model", "slip", "--configs", "bogus"], "--configs"),
    # scenario
    ("scenario", "missing", [], "NAME"),
    ("scenario", "negative", ["fig3.3", "--strides", "-3"], "--strides"),
    ("scenario", "zero", ["fig3.3", "--strides", "0"], "--strides"),
    ("scenario", "inf", ["fig3.3", "--strides", "inf"], "--strides"),
    ("scenario", "nan", ["fig3.3", "--strides", "nan"], "--strides"),
    ("scenario", "nonexistent path", ["fig3.3", "--csv", "nodir/x.csv"], "--csv"),
    ("scenario", "folder for file", ["fig3.3", "--csv", "adir"], "--csv"),
    ("scenario", "folder for file", ["fig3.3", "--out", "adir"], "--out"),
    ("scenario", "file for folder", ["fig3.3", "--out", "afile.txt/x.png"], "--out"),
    ("scenario", "unknown choice", ["bogus"], "scenario"),
    ("scenario", "unknown choice", ["fig3.3", "--plant", "bogus"], "--plant"),
    ("scenario", "bad extension", ["fig3.3", "--out", "x.xyz"], "--out"),
    ("scenario", "bad extension", ["fig3.3", "--csv", "x.xyz"], "--csv"),
    # analyze (issue 14)
    ("analyze", "missing", ["continuation", "--param", "k"], "--values"),
    ("analyze", "missing", ["viability", "--z", "1", "2", "3"], "--energy"),
    ("analyze", "negative", ["fixed-point", "--p", "-1", "9"], "--p"),
    ("analyze", "negative", ["fixed-point", "--X0", "-1.5", "2"], "--X0"),
    ("analyze", "zero", ["viability", "--energy", "0"], "--energy"),
    ("analyze", "zero", ["viability", "--z", "1", "2", "1", "--theta", "-0.3", "0", "3", "--energy", "100"], "--z"),
    ("analyze", "zero", ["basin", "--strides", "0"], "--strides"),
    ("analyze", "inf", ["fixed-point", "--free", "theta_td", "--target-z", "inf"], "--target-z"),
    ("analyze", "nan", ["basin", "--goal", "nan", "2"], "--goal"),
    ("analyze", "nan", ["continuation", "--param", "k", "--values", "1", "nan", "3"], "--values"),
    ("analyze", "nonexistent path", ["fixed-point", "--plot", "nodir/x.png"], "--plot"),
    ("analyze", "folder for file", ["fixed-point", "--plot", "adir"], "--plot"),
    ("analyze", "file for folder", ["viability", "--vibly", "--out", "afile.txt"], "--out"),
    ("analyze", "unknown choice", ["fixed-point", "--model", "bogus"], "--model"),
    ("analyze", "unknown choice", ["fixed-point", "--backend", "gpu"], "--backend"),
    ("analyze", "unknown choice", ["continuation", "--param", "mass", "--values", "1", "2", "3"], "--param"),
    ("analyze", "unknown choice", ["fixed-point", "--free", "foo", "--target-z", "1"], "--free"),
    ("analyze", "bad extension", ["basin", "--plot", "x.xyz"], "--plot"),
    ("analyze", "missing", ["basin", "--k-ratios", "0.5", "2", "3"], "--d-ratios"),
    ("analyze", "negative", ["basin", "--k-ratios", "-0.5", "2", "3", "--d-ratios", "0.5", "2", "3"], "--k-ratios"),
    # demo (its only argument is the output folder)
    ("demo", "missing", ["--out"], "--out"),
    ("demo", "file for folder", ["--out", "afile.txt"], "--out"),
    ("demo", "file for folder", ["--out", "afile.txt/sub"], "--out"),
    ("demo", "unknown choice", ["--bogus"], "--bogus"),
    # step
    ("step", "missing", ["--X", "1.5"], "--X"),
    ("step", "negative", ["--p", "-1", "5"], "--p"),
    ("step", "zero", ["--X", "0", "2"], "--X"),
    ("step", "inf", ["--u", "-0.2", "inf", "1"], "--u"),
    ("step", "nan", ["--X", "nan", "2"], "--X"),
    ("step", "unknown choice", ["--model", "bogus"], "--model"),
    # identify (code on branch ident-fit)
    ("identify", "missing", [], "LOG.csv"),
    ("identify", "missing", ["--example", "--rho0"], "--rho0"),
    ("identify", "negative", ["--example", "--rho0", "-1"], "--rho0"),
    ("identify", "zero", ["--example", "--rho0", "0"], "--rho0"),
    ("identify", "inf", ["--example", "--cutoff", "inf"], "--cutoff"),
    ("identify", "nan", ["--example", "--mass", "nan"], "--mass"),
    ("identify", "negative", ["--example", "--stride", "-1"], "--stride"),
    ("identify", "nonexistent path", ["nolog.csv", "--rho0", "0.225", "--m-leg", "0.3"], "nolog.csv"),
    ("identify", "nonexistent path", ["--example", "--json", "nodir/x.json"], "--json"),
    ("identify", "folder for file", ["adir", "--rho0", "0.225", "--m-leg", "0.3"], "adir"),
    ("identify", "folder for file", ["--example", "--plot", "adir"], "--plot"),
    ("identify", "file for folder", ["--example", "--plot", "afile.txt/x.png"], "--plot"),
    ("identify", "unknown choice", ["--example", "--fit", "bogus"], "--fit"),
    ("identify", "bad extension", ["--example", "--plot", "x.xyz"], "--plot"),
    ("identify", "bad extension", ["--example", "--json", "x.xyz"], "--json"),
    ("identify", "unknown choice", ["--running", "--example", "--model", "bogus"], "--model"),
    ("identify", "nan", ["--running", "--example", "--torque", "nan", "0.1"], "--torque"),
    # gait (running logs)
    ("gait", "missing", [], "LOG.csv"),
    ("gait", "missing", ["--example", "--rho0"], "--rho0"),
    ("gait", "negative", ["--example", "--rho0", "-1"], "--rho0"),
    ("gait", "zero", ["--example", "--mass", "0"], "--mass"),
    ("gait", "inf", ["--example", "--g", "inf"], "--g"),
    ("gait", "nan", ["--example", "--rho0", "nan"], "--rho0"),
    ("gait", "nonexistent path", ["nolog.csv"], "nolog.csv"),
    ("gait", "nonexistent path", ["--example", "--json", "nodir/x.json"], "--json"),
    ("gait", "folder for file", ["adir"], "adir"),
    ("gait", "folder for file", ["--example", "--json", "adir"], "--json"),
    ("gait", "file for folder", ["--example", "--plot", "afile.txt"], "--plot"),
    ("gait", "unknown choice", ["--example", "--angle-unit", "grad"], "--angle-unit"),
    ("gait", "bad extension", ["--example", "--json", "x.xyz"], "--json"),
    # robustness
    ("robustness", "missing", ["--seeds"], "--seeds"),
    ("robustness", "negative", ["--seeds", "-1"], "--seeds"),
    ("robustness", "zero", ["--strides", "0"], "--strides"),
    ("robustness", "zero", ["--strides", "2"], "--strides"),
    ("robustness", "nan", ["--seeds", "nan"], "--seeds"),
    ("robustness", "unknown choice", ["--model", "bogus"], "--model"),
    ("robustness", "unknown choice", ["--size", "huge"], "--size"),
    ("robustness", "unknown choice", ["--axes", "noise,bogus"], "--axes"),
    ("robustness", "unknown choice", ["--model", "slip", "--axes", "tau_max"], "--axes"),
    ("robustness", "file for folder", ["--out", "afile.txt/x"], "--out"),
    ("robustness", "file for folder", ["--out", "afile.txt"], "--out"),
    # codegen (code on branch approx-codegen)
    ("codegen", "missing", ["--model", "slip"], "--out"),
    ("codegen", "negative", ["--model", "slip", "--out", "c", "--gain", "-1"], "--gain"),
    ("codegen", "zero", ["--model", "slip", "--out", "c", "--mass", "0"], "--mass"),
    ("codegen", "inf", ["--model", "slip", "--out", "c", "--rho0", "inf"], "--rho0"),
    ("codegen", "nan", ["--model", "slip", "--out", "c", "--gain", "nan"], "--gain"),
    ("codegen", "file for folder", ["--model", "slip", "--out", "afile.txt"], "--out"),
    ("codegen", "file for folder", ["--model", "slip", "--out", "afile.txt/sub"], "--out"),
    ("codegen", "unknown choice", ["--model", "slip", "--out", "c", "--functions", "bogus"], "--functions"),
    ("codegen", "unknown choice", ["--model", "slip", "--out", "c", "--hop-liftoff", "bogus"], "--hop-liftoff"),
]



def _snapshot(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.is_dir(), p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*"))}


class WorkStarted(AssertionError):
    """Raised by the traps: a bad argument reached the work."""


@pytest.fixture
def traps(monkeypatch):
    """Replace every function that does a subcommand's work by a trap."""
    import slipcas.analysis
    import slipcas.cli.accuracy
    import slipcas.cli.scenario
    import slipcas.codegen.exports
    import slipcas.control
    import slipcas.control.studies.montecarlo
    import slipcas.control.studies.robustness
    import slipcas.control.studies.scenarios
    import slipcas.identification
    import slipcas.identification.running

    def trap(*a, **k):
        raise WorkStarted("work started before the arguments were checked")

    for mod, name in ((slipcas.cli.accuracy, "sample_strides"), (slipcas.control, "build_table"),
                      (slipcas.control.studies.montecarlo, "run_study"), (slipcas.control.studies.scenarios, "run_scenario"),
                      (slipcas.cli.scenario, "run_and_write"), (slipcas.identification, "identify"),
                      (slipcas.codegen, "generate"), (slipcas.analysis, "find_fixed_point"),
                      (slipcas.analysis, "continuation"), (slipcas.analysis, "viability"),
                      (slipcas.analysis, "basin"), (slipcas.identification, "identify_running"),
                      (slipcas.identification.running, "read_run_log"),
                      (slipcas.control.studies.robustness, "run_robustness")):
        monkeypatch.setattr(mod, name, trap)


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile.txt").write_text("not a folder\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _check_bad(argv, expect, root, capsys):
    before = _snapshot(root)
    code = main(argv)
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, f"exit code {code}; stderr: {err!r}"
    assert "Traceback" not in err
    assert len(lines) == 1, f"expected one line on stderr, got {lines}"
    assert expect in lines[0], f"{expect!r} not named in {lines[0]!r}"
    assert _snapshot(root) == before, "something was written"


def _params():
    for sub, cls, argv, expect in CASES:
        yield pytest.param(sub, argv, expect, id=f"{sub}-{cls}-{' '.join(argv) or 'none'}")


@pytest.mark.parametrize("sub,argv,expect", list(_params()))
def test_bad_argument(sub, argv, expect, workdir, traps, capsys):
    _check_bad([sub, *argv], expect, workdir, capsys)


def test_every_subcommand_has_rows():
    """The matrix covers every subcommand `slipcas --help` lists."""
    from slipcas.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) == {c[0] for c in CASES}


@pytest.fixture
def readonly_dir(tmp_path):
    """A read-only tmpfs mount: the one folder even root cannot write into."""
    d = tmp_path / "ro"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=16k", "tmpfs", str(d)], capture_output=True)
    if r.returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here (needs root)")
    yield d
    subprocess.run(["umount", str(d)], check=False)


@pytest.mark.parametrize("argv,expect", [
    (["accuracy", "--out", "{ro}/x.png"], "--out"),
    (["table", "--model", "slip", "--out", "{ro}/t.csv"], "--out"),
    (["scenario", "fig3.3", "--out", "{ro}/x.png"], "--out"),
    (["study", "--model", "slip", "--out", "{ro}"], "--out"),
    (["demo", "--out", "{ro}/sub"], "--out"),
    (["codegen", "--model", "slip", "--out", "{ro}/c"], "--out"),
    (["identify", "--example", "--plot", "{ro}/x.png"], "--plot"),
    (["analyze", "fixed-point", "--plot", "{ro}/x.png"], "--plot"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else v)
def test_read_only_folder(argv, expect, readonly_dir, workdir, traps, capsys):
    argv = [a.format(ro=readonly_dir) for a in argv]
    _check_bad(argv, expect, workdir, capsys)


def _subprocess(args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=120)


def test_real_exit_code_and_no_casadi_import(workdir):
    """Through the real interpreter: exit code 2, one line, and the bad argument was
    refused before casadi (or any map) was imported."""
    code = ("import sys\nfrom slipcas.cli import main\nrc = main(sys.argv[1:])\n"
            "print('casadi' in sys.modules, 'matplotlib' in sys.modules)\nsys.exit(rc)\n")
    r = _subprocess(["-c", code, "table", "--model", "slip", "--z", "1.3", "1.7", "inf"], workdir)
    assert r.returncode == 2
    assert r.stdout.split() == ["False", "False"]
    assert r.stderr.count("\n") == 1 and "--z" in r.stderr
    r = _subprocess(["-m", "slipcas", "accuracy", "--samples", "0"], workdir)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "--samples" in r.stderr
