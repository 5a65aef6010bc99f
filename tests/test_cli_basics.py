import subprocess
import sys

import numpy as np

import slipcas
from slipcas.cli import main
from slipcas.maps.reference import reference_stride


def test_version_and_help(capsys):
    out = subprocess.run([sys.executable, "-m", "slipcas", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and slipcas.__version__ in out.stdout
    out = subprocess.run([sys.executable, "-m", "slipcas", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "step" in out.stdout and "SI" in out.stdout


def test_step_prints_the_reference_next_apex(capsys):
    X, u, p = [1.5, 2.0], [-0.2, 0.97, 1.0], [1400.0, 9.0]
    assert main(["step", "--X", *map(str, X), "--u", *map(str, u), "--p", *map(str, p)]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if "next apex" in ln][0]
    z = float(line.split("z = ")[1].split()[0])
    ydot = float(line.split("ydot = ")[1].split()[0])
    np.testing.assert_allclose([z, ydot], reference_stride(slipcas.Slip(), X, u, p).X_next, rtol=1e-8)


def test_step_failure_exits_2_with_reason(capsys):
    assert main(["step", "--X", "0.5", "2"]) == 2
    assert "ApexBelowTouchdown" in capsys.readouterr().err


def test_step_help_states_units(capsys):
    try:
        main(["step", "--help"])
    except SystemExit:
        pass
    text = capsys.readouterr().out
    assert "[m/s]" in text and "[N/m]" in text and "[rad]" in text


def test_usage_errors_are_one_line_and_returned(capsys):
    """A bad argument: main() returns 2 (no SystemExit), one stderr line naming it; --help
    still exits 0 through SystemExit as argparse does."""
    assert main(["step", "--X", "1.5", "abc"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--X" in err[0] and err[0].startswith("slipcas step: error:")
    try:
        main(["--help"])
    except SystemExit as exc:
        assert exc.code == 0
    else:
        raise AssertionError("--help did not exit")


def test_validators_of_common():
    import argparse

    import pytest

    from slipcas.cli import _common as c

    assert c.positive_int("3") == 3 and c.nonneg_int("0") == 0 and c.finite_float("-1.5") == -1.5
    for f, bad in ((c.positive_int, "0"), (c.positive_int, "1.5"), (c.nonneg_int, "-1"),
                   (c.finite_float, "nan"), (c.finite_float, "-inf"), (c.positive_float, "0"),
                   (c.nonneg_float, "-0.1"), (c.choice("a", "b"), "c")):
        with pytest.raises(argparse.ArgumentTypeError):
            f(bad)
    with pytest.raises(c.CliError, match="--n: must be a positive integer"):
        c.check(c.positive_int, -2, "--n")
    assert c.check(c.positive_int, None, "--n") is None


def test_listing_imports_no_subcommand_and_summaries_match():
    """``slipcas --help`` lists every subcommand from one-line summaries without importing
    any subcommand module (nor casadi); each summary is the line its module registers."""
    import argparse
    import subprocess
    import sys

    import slipcas.cli as cli

    code = ("import sys, slipcas.cli as c\n"
            "try:\n    c.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('slipcas.cli.') and not "
            "m.split('.')[-1].startswith('_')), 'casadi' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[] False"
    full = cli.build_parser()
    sub = next(a for a in full._actions if isinstance(a, argparse._SubParsersAction))
    assert {c.dest: c.help for c in sub._choices_actions} == cli.SUMMARIES
    assert sorted(cli.SUMMARIES) == cli.subcommands()
