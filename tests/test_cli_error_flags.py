"""Every error path of every subcommand names command-line flags, never Python option names.

Issue 28, item 2: a user of ``slipcas identify`` was told to "give time_column=..." or
"give height_unit='mm'" -- options of the Python API, not of the command line. This test
walks every error site of every subcommand module (each ``raise CliError`` /
``raise _BadArgument`` / ``raise ArgumentTypeError``, each ``fail(...)`` and each
``print(..., file=sys.stderr)`` inside an ``except`` block, found in the source with
:mod:`ast`), runs a command line that reaches it (a line tracer proves it was reached), and
checks the error line:

* it is one line with exit code 1 or 2 and no traceback;
* it suggests no Python keyword argument (``name=...``, ``name='mm'``, ``name=(..)``);
* every ``--flag`` it names is a flag of that subcommand.

The library messages that carry a suggestion (a unit to set, a column to name, a scale
to give) are reached through real logs written here. Work that would take long (a study,
code generation) is replaced by a stand-in raising the library's own error.
"""
from __future__ import annotations

import argparse
import ast
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import slipcas.cli as cli_pkg
from slipcas.cli import build_parser, main

CLI_DIR = Path(cli_pkg.__file__).parent
ERROR_CALLS = {"CliError", "_BadArgument", "ArgumentTypeError"}
PY_KWARG = re.compile(r"\b[a-z_][a-z0-9_]*=(\.\.\.|'|\"|\()")
FLAG = re.compile(r"(?<![\w-])--[a-zA-Z][\w-]*")


def error_sites(path: Path) -> list[tuple[int, int]]:
    """(first line, last line) of every error statement of a CLI module."""
    tree = ast.parse(path.read_text())
    sites = []
    handlers = [n for n in ast.walk(tree) if isinstance(n, ast.ExceptHandler)]
    in_handler = {id(m) for h in handlers for m in ast.walk(h)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
            f = node.exc.func
            if (getattr(f, "id", None) or getattr(f, "attr", None)) in ERROR_CALLS:
                sites.append((node.lineno, node.end_lineno))
        elif isinstance(node, ast.Call):
            name = getattr(node.func, "id", None) or getattr(node.func, "attr", None)
            if name == "fail":
                sites.append((node.lineno, node.end_lineno))
            elif name == "print" and id(node) in in_handler and any(k.arg == "file" for k in node.keywords):
                sites.append((node.lineno, node.end_lineno))
    return sorted(set(sites))


def subcommand_flags() -> dict[str, set[str]]:
    """Every option string of every subcommand (and of its own subcommands)."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = {}

    def walk(p, acc):
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for q in a.choices.values():
                    walk(q, acc)
            acc.update(a.option_strings)
        return acc

    for name, p in sub.choices.items():
        out[name] = walk(p, set())
    return out


# ------------------------------------------------------------------ logs written here
def _hops(rate=1000.0, n_hops=4, apex=0.42, rho0=0.225, g=9.81):
    """Ballistic flights between touchdowns at rho0 joined by half-sine stances (heights m,
    times s): enough of a hop log for the unit checks, written independently of the
    package's simulator."""
    t_up = np.sqrt(2 * (apex - rho0) / g)
    v = g * t_up
    ts, zs, t0 = [], [], 0.0
    for _ in range(n_hops):
        tt = np.arange(0.0, 2 * t_up, 1 / rate)
        ts.append(t0 + tt)
        zs.append(rho0 + v * tt - g * tt**2 / 2)
        t0 += 2 * t_up
        ts_st = np.arange(0.0, 0.08, 1 / rate)
        ts.append(t0 + ts_st)
        zs.append(rho0 - 0.03 * np.sin(np.pi * ts_st / 0.08))
        t0 += 0.08
    return np.concatenate(ts), np.concatenate(zs)


def _write(path: Path, header: str, cols) -> str:
    rows = "\n".join(",".join(f"{v:.7g}" for v in r) for r in zip(*cols))
    path.write_text(header + "\n" + rows + "\n")
    return str(path)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    t, z = _hops()
    out = {
        "ms_as_s": _write(d / "ms_as_s.csv", "time [s],z [m]", (t * 1e3, z)),
        "mm_as_m": _write(d / "mm_as_m.csv", "time [s],z [m]", (t, z * 1e3)),
        "nocol": _write(d / "nocol.csv", "stamp,enc", (t, z)),
        "counts": _write(d / "counts.csv", "time [s],z [counts]", (t, np.round(z * 5000))),
        "scaled": _write(d / "scaled.csv", "time [s],z [m]", (t, z * 37.0)),
        "good": _write(d / "good.csv", "time [s],z [m]", (t, z)),
    }
    tr = np.arange(0, 1.0, 1e-3)
    run_cols = (tr, 1.4 * tr, 0.27 + 0 * tr, np.degrees(-0.4 + 0 * tr))
    out["run_deg"] = _write(d / "run_deg.csv", "time [s],y [m],z [m],theta [rad]", run_cols)
    out["run_mm"] = _write(d / "run_mm.csv", "time [s],y [m],z [m],theta [rad]",
                           (tr, 1.4 * tr, 270 + 0 * tr, -0.4 + 0 * tr))
    out["run_nocol"] = _write(d / "run_nocol.csv", "time [s],y [m],height [m],theta [rad]",
                              (tr, 1.4 * tr, 0.27 + 0 * tr, -0.4 + 0 * tr))
    return out


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile.txt").write_text("not a folder\n")
    (tmp_path / "fig3.3.png").mkdir()
    (tmp_path / "t.npz").mkdir()
    (tmp_path / "study_slip_small").write_text("not a folder\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _raiser(exc):
    def f(*a, **k):
        raise exc
    return f


def _stand_ins():
    """name -> (module, attribute, replacement) for work that would take long."""
    from slipcas.control.studies.montecarlo import StudyFolderBusy, StudyWorkerDied

    return {
        "study_busy": ("slipcas.control.studies.montecarlo", "run_study",
                       _raiser(StudyFolderBusy("study folder x is in use by process 1; wait for it or "
                                               "give another --out"))),
        "study_died": ("slipcas.control.studies.montecarlo", "run_study",
                       _raiser(StudyWorkerDied("a worker process died (killed?); resume with the command below",
                                                         "slipcas study --model slip --out s"))),
        "study_oserror": ("slipcas.control.studies.montecarlo", "run_study",
                          _raiser(OSError(28, "No space left on device"))),
        "study_value": ("slipcas.control.studies.montecarlo", "run_study",
                        _raiser(ValueError("chunk_size must be positive"))),
        "codegen_fail": ("slipcas.codegen", "generate", _raiser(OSError(28, "No space left on device"))),
        "demo_mkdir": ("pathlib.Path", "mkdir", _raiser(OSError(28, "No space left on device"))),
        "table_value": ("slipcas.control", "build_table", _raiser(ValueError("table grid too large"))),
        "analyze_step": ("slipcas.analysis", "find_fixed_point",
                         _raiser(__import__("slipcas").StepError("no liftoff"))),
        "analyze_model": ("slipcas.cli.analyze", "model_from_args",
                          _raiser(ValueError("m must be positive, got -1"))),
        "codegen_model": ("slipcas.cli.codegen", "model_from_args",
                          _raiser(ValueError("m must be positive, got -1"))),
        "analyze_value": ("slipcas.analysis", "find_fixed_point",
                          _raiser(ValueError("target needs a free control (free=...) to meet it"))),
        "identify_oserror": ("slipcas.identification.result.IdentificationResult", "to_json",
                             _raiser(OSError(28, "No space left on device"))),
        # a Dask scheduler lost mid-run (tests/test_cluster_faults.py kills a real one)
        "cluster_lost": ("slipcas.cli._cluster", "from_args", _raiser(_cluster_lost())),
        "firmware_fail": ("slipcas.codegen.firmware", "write_firmware",
                          _raiser(ValueError("unknown board 'x' (known: mps2-an386, mps2-an500)"))),
    }


def _cluster_lost():
    from slipcas.cluster import ClusterLost

    return ClusterLost("lost the Dask scheduler at tcp://127.0.0.1:8786; the finished chunks are saved")


# (subcommand, argv after it, stand-in or None, log names to format into argv)
EX = ["--example"]
CASES = [
    # accuracy
    ("accuracy", ["--out", "x.xyz"], None),
    ("accuracy", ["--variant", "bogus"], None),
    ("accuracy", ["--model", "slip", "--variant", "aas_tdslip_only_bogus"], None),
    # analyze
    ("analyze", ["continuation", "--param", "k", "--values", "1", "2", "1.5"], None),
    ("analyze", ["continuation", "--param", "k", "--values", "2", "1", "3"], None),
    ("analyze", ["fixed-point", "--plot", "x.xyz"], None),
    ("analyze", ["fixed-point", "--p", "-1", "2"], None),
    ("analyze", ["fixed-point", "--X0", "-1", "2"], None),
    ("analyze", ["fixed-point"], "analyze_model"),
    ("analyze", ["fixed-point", "--free", "bogus"], None),
    ("analyze", ["fixed-point", "--free", "theta_td"], None),
    ("analyze", ["fixed-point", "--target-z", "1.5"], None),
    ("analyze", ["continuation", "--param", "bogus", "--values", "1", "2", "3"], None),
    ("analyze", ["continuation", "--param", "k"], None),
    ("analyze", ["fixed-point"], "analyze_step"),
    ("analyze", ["fixed-point"], "analyze_value"),
    ("analyze", ["viability", "--z", "1", "2", "3"], None),
    ("analyze", ["viability", "--energy", "20", "--z", "0.5", "1.5", "3", "--theta", "-2", "0", "3"], None),
    ("analyze", ["viability", "--energy", "20", "--z", "-0.5", "1.5", "3", "--theta", "-1", "0", "3"], None),
    ("analyze", ["basin", "--z", "-1", "1", "3"], None),
    ("analyze", ["basin", "--k-ratios", "0.5", "1.5", "3"], None),
    ("analyze", ["basin", "--k-ratios", "-0.5", "1.5", "3", "--d-ratios", "0.5", "1.5", "3"], None),
    # codegen
    ("codegen", ["--model", "slip", "--out", "c", "--gain", "x"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--gain", "inf"], None),
    ("codegen", ["--model", "slip"], None),
    ("codegen", ["--model", "slip", "--out", ""], None),
    ("codegen", ["--model", "slip", "--out", "afile.txt"], None),
    ("codegen", ["--model", "slip", "--out", "afile.txt/c"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--functions", "bogus"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--functions", ","], None),
    ("codegen", ["--model", "slip", "--out", "c", "--rho0", "0.1", "--mass", "1", "--g", "9.81",
                 "--rho-min", "0.5"], None),
    ("codegen", ["--model", "slip", "--out", "/proc/slipcas-no-such/c"], None),
    ("codegen", ["--model", "slip", "--out", "c"], "codegen_model"),
    ("codegen", ["--model", "slip", "--out", "c", "--gain", "2"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--max-rel-step", "0"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--tau-max", "3"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--fallback-control", "3", "1", "1"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--k", "-1"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--d", "-1"], None),
    ("codegen", ["--model", "slip", "--out", "c"], "codegen_fail"),
    ("codegen", ["--model", "slip", "--out", "c", "--functions", "approx_map", "--firmware", "mps2-an386"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--functions", "deadbeat,adaptive_update,exact_map",
                 "--firmware", "mps2-an386", "--firmware-controller", "exact"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--functions", "deadbeat,adaptive_update,exact_map",
                 "--firmware", "mps2-an386", "--firmware-strides", "0"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--firmware-controller", "aas"], None),
    ("codegen", ["--model", "slip", "--out", "c", "--functions", "deadbeat,adaptive_update,exact_map",
                 "--firmware", "mps2-an386"], "firmware_fail"),
    ("analyze", ["basin", "--executor", "dask"], "cluster_lost"),
    ("robustness", ["--model", "slip", "--executor", "dask"], "cluster_lost"),
    ("study", ["--model", "slip", "--out", "s", "--executor", "dask"], "cluster_lost"),
    ("table", ["--model", "slip", "--executor", "dask"], "cluster_lost"),
    # demo
    ("demo", ["--out", "d"], "demo_mkdir"),
    # gait
    ("gait", ["--json", "x.xyz"], None),
    ("gait", [], None),
    ("gait", ["{good}", "--example"], None),
    ("gait", ["{run_deg}"], None),
    ("gait", ["{run_mm}"], None),
    ("gait", ["{run_nocol}"], None),
    # identify
    ("identify", ["--plot", "x.xyz"], None),
    ("identify", ["--json", "x.xyz"], None),
    ("identify", [], None),
    ("identify", ["{good}"], None),
    ("identify", ["{good}", "--rho0", "0.225"], None),
    ("identify", ["{good}", "--rho0", "0.225", "--m-leg-sd", "0.1", "--mass", "2"], None),
    ("identify", ["{good}", "--rho0", "0.225", "--m-leg", "0", "--m-leg-sd", "0.1"], None),
    ("identify", ["{good}", "--rho0", "0.225", "--m-leg", "0.3", "--mass-sd", "0.1"], None),
    ("identify", ["{good}", "--rho0", "0.225", "--m-leg", "0.3", "--height-unit", "counts"], None),
    ("identify", ["{good}", "--rho0", "0.225", "--m-leg", "0.3", "--counts-per-m", "100"], None),
    ("identify", ["{ms_as_s}", "--rho0", "0.225", "--m-leg", "0.3"], None),
    ("identify", ["{mm_as_m}", "--rho0", "0.225", "--m-leg", "0.3"], None),
    ("identify", ["{nocol}", "--rho0", "0.225", "--m-leg", "0.3"], None),
    ("identify", ["{counts}", "--rho0", "0.225", "--m-leg", "0.3"], None),
    ("identify", ["{good}", "--rho0", "0.225", "--m-leg", "0.3", "--counts-per-m", "100",
                  "--height-unit", "m"], None),
    ("identify", ["{scaled}", "--rho0", "0.225", "--m-leg", "0.3"], None),
    ("identify", ["--example", "--plot", "a.png", "--stride", "999"], None),
    ("identify", ["--example", "--json", "a.json"], "identify_oserror"),
    ("identify", ["--running"], None),
    ("identify", ["--running", "--example", "--m-leg", "0.3"], None),
    ("identify", ["--running", "--example", "--model", "slip", "--torque-profile", "constant"], None),
    ("identify", ["--running", "{run_deg}"], None),
    ("identify", ["--running", "{run_nocol}"], None),
    # robustness
    ("robustness", ["--axes", "bogus"], None),
    ("robustness", ["--model", "slip", "--axes", "tau_max"], None),
    ("robustness", ["--strides", "2"], None),
    ("robustness", ["--out", "afile.txt"], None),
    # scenario
    ("scenario", [], None),
    ("scenario", ["bogus"], None),
    ("scenario", ["fig3.3", "--csv", "x.xyz"], None),
    ("scenario", ["fig3.3"], None),  # fig3.3.png is a folder in the work folder
    # step
    ("step", ["--X", "-1", "2"], None),
    ("step", ["--p", "-1", "2"], None),
    ("step", ["--model", "slip", "--X", "0.5", "2"], None),
    # study
    ("study", ["--model", "slip", "--out", "afile.txt"], None),
    ("study", ["--model", "slip"], None),  # study_slip_small is a file in the work folder
    ("study", ["--model", "slip", "--out", "s"], "study_value"),
    ("study", ["--model", "slip", "--out", "s"], "study_busy"),
    ("study", ["--model", "slip", "--out", "s"], "study_died"),
    ("study", ["--model", "slip", "--out", "s"], "study_oserror"),
    # table
    ("table", ["--model", "slip", "--z", "1.3", "1.7", "2.5"], None),
    ("table", ["--model", "slip", "--z", "1.7", "1.3", "3"], None),
    ("table", ["--model", "slip", "--z", "-1.3", "1.7", "3"], None),
    ("table", ["--model", "slip", "--out", "afile.txt/t.csv"], None),
    ("table", ["--model", "slip", "--out", "t.csv"], None),  # t.npz is a folder
    ("table", ["--model", "slip"], "table_value"),
]


class Tracer:
    """Records the lines executed in the CLI modules."""

    def __init__(self):
        self.hit: dict[str, set[int]] = {}

    def __call__(self, frame, event, arg):
        fn = frame.f_code.co_filename
        if not fn.startswith(str(CLI_DIR)):
            return None
        if event == "line":
            self.hit.setdefault(Path(fn).name, set()).add(frame.f_lineno)
        return self

    def __enter__(self):
        self._old = sys.gettrace()
        sys.settrace(self)
        return self

    def __exit__(self, *exc):
        sys.settrace(self._old)


def _run_case(sub, argv, stand_in, logs, capsys):
    import importlib

    argv = [a.format(**logs) for a in argv]
    with pytest.MonkeyPatch.context() as mp:
        if stand_in is not None:
            mod, attr, fn = _stand_ins()[stand_in]
            if mod.split(".")[-1][0].isupper():  # a class
                mname, cname = mod.rsplit(".", 1)
                target = getattr(importlib.import_module(mname), cname)
            else:
                target = importlib.import_module(mod)
            mp.setattr(target, attr, fn)
        try:
            code = main([sub, *argv])
        except SystemExit as exc:  # a subparser's own one-line error (codegen)
            code = exc.code
    out, err = capsys.readouterr()
    # first-use compile notes of the compiled cache are not errors
    err = "\n".join(ln for ln in err.splitlines() if not ln.startswith("slipcas: compiling"))
    return code, err


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_every_error_path_names_flags_of_its_subcommand(logs, workdir, capsys):
    flags = subcommand_flags()
    tracer = Tracer()
    problems = []
    with tracer:
        for sub, argv, stand_in in CASES:
            code, err = _run_case(sub, argv, stand_in, logs, capsys)
            lines = [ln for ln in err.splitlines() if ln.strip()]
            case = f"slipcas {sub} {' '.join(argv)}" + (f" [{stand_in}]" if stand_in else "")
            if code not in (1, 2) or "Traceback" in err or len(lines) != 1:
                problems.append(f"{case}: exit {code}, stderr {err!r}")
                continue
            line = lines[0]
            if PY_KWARG.search(line):
                problems.append(f"{case}: Python option in {line!r}")
            unknown = [f for f in FLAG.findall(line) if f not in flags[sub]]
            if unknown:
                problems.append(f"{case}: {unknown} are not flags of {sub}: {line!r}")
    missed = []
    for path in sorted(CLI_DIR.glob("*.py")):
        if path.name.startswith("_"):
            continue  # the shared validators: their messages are prefixed by the flag (test_cli_matrix)
        hit = tracer.hit.get(path.name, set())
        for first, last in error_sites(path):
            if not hit & set(range(first, last + 1)):
                missed.append(f"{path.name}:{first}")
    assert not problems, "\n".join(problems)
    assert not missed, "error sites no case reaches: " + ", ".join(missed)
