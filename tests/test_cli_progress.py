"""Progress bars of the command line: the same two flags on every subcommand (``--progress``
forces the bar when piped, ``--quiet`` turns it off), a bar on a terminal for a long command,
nothing when piped, plain lines with ``--progress``."""
import argparse
import io
import os
import pty
import subprocess
import sys

import pytest

from slipcas.cli import build_parser, main
from slipcas.progress import Progress, Stages, mode


def _leaf_parsers():
    """(name, parser) of every subcommand that runs something (analyze's analyses included)."""
    def walk(name, p):
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            yield name, p
            return
        for n, q in subs[0].choices.items():
            yield from walk(f"{name} {n}".strip(), q)

    yield from walk("", build_parser())


def _progress_flags(p):
    return {o: a for a in p._actions for o in a.option_strings if o in ("--progress", "--quiet")}


def test_every_subcommand_has_the_same_progress_flags():
    leaves = dict(_leaf_parsers())
    assert {"identify", "codegen", "gait", "table", "study", "demo", "robustness", "accuracy",
            "analyze basin"} <= set(leaves)
    shapes = {}
    for name, p in leaves.items():
        flags = _progress_flags(p)
        assert set(flags) == {"--progress", "--quiet"}, name
        shapes[name] = tuple((o, a.dest, a.help) for o, a in sorted(flags.items()))
    assert len(set(shapes.values())) == 1, shapes


def test_progress_and_quiet_exclude_each_other(capsys):
    assert main(["step", "--progress", "--quiet"]) == 2
    assert "not allowed with" in capsys.readouterr().err


def test_mode_reads_the_three_values_and_refuses_others():
    assert mode(True) == (True, False) and mode(False) == (False, False) and mode("force") == (True, True)
    with pytest.raises(ValueError, match="force"):
        mode("always")
    with pytest.raises(ValueError, match="force"):
        Progress(3, enabled="yes")


def test_stages_count_each_stage_and_name_the_running_one():
    out = io.StringIO()
    with Stages(["read", "fit"], "identify", enabled="force", stream=out) as st:
        st.stage("read")
        st.stage("fit")
    text = out.getvalue()
    assert "identify: fit" in text and "2/2" in text and "\r" not in text
    piped = io.StringIO()
    with Stages(["read"], "identify", stream=piped) as st:
        st.stage("read")
    assert piped.getvalue() == ""


def _run(args, tty: bool):
    """Run ``slipcas ARGS`` in a child process with stderr on a pseudo-terminal or a pipe;
    return (exit code, stderr text)."""
    cmd = [sys.executable, "-m", "slipcas", *args]
    env = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "100"}
    if not tty:
        p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, timeout=300)
        return p.returncode, p.stderr.decode(errors="replace")
    master, slave = pty.openpty()
    try:
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=slave, env=env)
        os.close(slave)
        slave = None
        data = b""
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:  # the child closed the terminal
                break
            if not chunk:
                break
            data += chunk
        return p.wait(timeout=300), data.decode(errors="replace")
    finally:
        os.close(master)
        if slave is not None:
            os.close(slave)


GAIT = ["gait", "--example"]


@pytest.mark.skipif(not hasattr(pty, "openpty"), reason="needs a pseudo-terminal")
def test_a_long_command_draws_a_bar_on_a_terminal():
    code, err = _run(GAIT, tty=True)
    assert code == 0
    assert "gait: metrics" in err and "3/3" in err and "\r" in err, repr(err)


def test_piped_nothing_and_with_progress_one_line_per_redraw(capsys):
    """In-process: pytest's captured stderr is no terminal, as a pipe."""
    assert main(GAIT) == 0
    assert capsys.readouterr().err == ""
    assert main([*GAIT, "--progress"]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = err.splitlines()
    assert len(lines) >= 3 and all(ln.startswith("gait") for ln in lines), lines
    assert "3/3" in lines[-1]


@pytest.mark.slow  # a third run of the command (the first two are in the default set)
@pytest.mark.skipif(not hasattr(pty, "openpty"), reason="needs a pseudo-terminal")
def test_quiet_draws_nothing_on_a_terminal():
    code, err = _run([*GAIT, "--quiet"], tty=True)
    assert code == 0 and "gait:" not in err, repr(err)


@pytest.mark.slow  # a whole identification (~5 s)
def test_identify_shows_its_stages_with_progress(capsys):
    assert main(["identify", "--example", "--progress"]) == 0
    err = capsys.readouterr().err
    stages = [s for s in ("read", "segment", "fit", "intervals") if f"identify: {s}" in err]
    assert stages == ["read", "segment", "fit", "intervals"], err
    assert "4/4" in err.splitlines()[-1]


@pytest.mark.slow  # builds the exact map (~5 s on a loaded machine)
def test_accuracy_draws_its_bar_only_when_asked(capsys):
    from slipcas.cli.accuracy import sample_strides
    from slipcas.models.registry import model_from_name

    model = model_from_name("slip")
    sample_strides(model, 5, progress=True)  # stderr is captured: no terminal, nothing drawn
    assert capsys.readouterr().err == ""
    sample_strides(model, 5, progress="force")
    lines = capsys.readouterr().err.splitlines()
    assert lines and "5/5" in lines[-1] and "valid strides" in lines[-1]
