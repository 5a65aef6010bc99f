"""Every export builds with its own Makefile, stale files of earlier exports go (only
those slipcas wrote), full summaries, the example on the export's own parameters, CLI
options for limits and fallback checked before any work."""
from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

import slipcas
from slipcas.codegen import MANIFEST, example_defaults, generate, read_manifest

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                                reason="needs gcc and make")

#: CasADi's part at -O0: the tests check that things build and link, not speed
FAST = "CASADI_CFLAGS=-std=c99 -O0 -Wall"


def _make(folder, *targets):
    r = subprocess.run(["make", "-C", str(folder), FAST, *targets], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "warning" not in r.stderr, r.stderr[-3000:]
    return r


def _run_example(folder) -> dict[str, list[float]]:
    r = subprocess.run([str(folder / "example_main")], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    out = {}
    for line in r.stdout.splitlines():
        name, *vals = line.split()
        out[name] = vals
    return out


@pytest.fixture(scope="module")
def reexport(tmp_path_factory):
    """A controller export, a user's own file, then a subset export into the same folder
    (an example_main.c that calls only the functions of the subset, so that it links)."""
    model = slipcas.Slip()
    out = tmp_path_factory.mktemp("reexport")
    first = generate(model, out, functions=("approx_map", "deadbeat", "adaptive_update"))
    (out / "my_notes.txt").write_text("mine")
    (out / "my_main.c").write_text("int main(void) { return 0; }\n")
    second = generate(model, out, functions=("approx_map", "hop_stride"))
    _make(out)
    return model, out, first, second


def test_subset_builds_and_runs_with_its_own_makefile(reexport):
    model, out, _, gen = reexport
    got = _run_example(out)
    assert "deadbeat_status" not in got and "update_status" not in got
    # the C numbers are the Python Functions' numbers on the export's own inputs
    ex = gen.example
    ref = model.approx_map(**_aas(model))(ex["X"], ex["u0"], ex["p_true"])
    assert int(got["approx_map_status"][0]) == int(ref[9]) == 0
    np.testing.assert_allclose([float(v) for v in got["approx_map.X_next"]], np.asarray(ref[0]).ravel(),
                               rtol=0, atol=1e-12)
    assert int(got["hop_stride_status"][0]) == 0
    assert subprocess.run([str(out / "bench_main"), "0.001"], capture_output=True).returncode == 0


def _aas(model):
    from slipcas.control.adaptive.controller import DEFAULT_MAP_OPTIONS

    return DEFAULT_MAP_OPTIONS[model.name]


def test_reexport_rewrites_slipcas_files_and_keeps_the_users(reexport):
    _, out, first, second = reexport
    assert (out / "my_notes.txt").read_text() == "mine" and (out / "my_main.c").exists()
    listed = read_manifest(out)
    assert listed == {f.name for f in second.files} - {MANIFEST}
    assert "my_notes.txt" not in listed
    text = (out / "example_main.c").read_text()
    assert "deadbeat_eval" not in text and "approx_map_eval" in text and "hop_stride_eval" in text


def test_stale_files_removed_only_if_slipcas_wrote_them(tmp_path):
    model = slipcas.Slip()
    generate(model, tmp_path, functions=("approx_map",))
    (tmp_path / "my_file.c").write_text("keep")
    # an export without the example files removes the earlier Makefile, example, README
    gen = generate(model, tmp_path, functions=("approx_map",), example=False)
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {f.name for f in gen.files} | {"my_file.c"}
    for stale in ("Makefile", "example_main.c", "bench_main.c", "README.md"):
        assert stale not in names
    # a manifest naming files outside the folder or the user's file does not reach them
    outside = tmp_path.parent / "outside.txt"
    outside.write_text("x")
    (tmp_path / MANIFEST).write_text(f"../outside.txt\n{outside}\n.hidden\n")
    generate(model, tmp_path, functions=("approx_map",), example=False)
    assert outside.exists() and (tmp_path / "my_file.c").exists()


def test_readme_has_full_summaries(reexport):
    _, out, _, gen = reexport
    readme = (out / "README.md").read_text()
    for e in gen.exports:
        assert " ".join(e.summary.split()) in readme
    first = generate(slipcas.TdSlip(), out.parent / "td_readme", functions=("deadbeat",), example=True)
    text = (first.out_dir / "README.md").read_text()
    assert re.search(r"Deadbeat control \(3\.1\) of the tdslip model by inverting the AAS map", text)


def test_example_uses_the_exports_own_parameters():
    # a 3 kg TD-SLIP: the reference k range carried over in k rho0/(m g); before 4800 N/m
    light = slipcas.TdSlip(m=3.0)
    d = example_defaults(light)
    assert d["p_true"][0] == pytest.approx(4800.0 * 3.0 / 4.0)
    assert d["p_true"][1] == pytest.approx(9.0 * 3.0 / 4.0)
    assert example_defaults(slipcas.TdSlip())["p_true"] == [4800.0, 9.0]
    # the Python deadbeat solves the example for the scaled model (so the C one can)
    from slipcas.control.deadbeat.solver import Deadbeat

    u = Deadbeat(light, map="approx", map_options=_aas(light))(d["X"], d["X_goal"], d["p_hat"])
    assert np.all(np.isfinite(u))
    assert example_defaults(light, [5000.0, 7.0])["p_true"] == [5000.0, 7.0]
    with pytest.raises(ValueError, match="example_p"):
        example_defaults(light, [-1.0, 7.0])


def test_generate_checks_arguments_before_writing(tmp_path):
    model = slipcas.TdSlip()
    target = tmp_path / "never"
    for kw in ({"functions": ["nope"]}, {"gain": 3.0}, {"rcond": 0.0}, {"fallback_control": [0.0, 0.0]},
               {"fallback_control": [0.0, 0.0, -0.1]}, {"hop_liftoff": "x"}, {"example_p": [0.0, 1.0]}):
        with pytest.raises(ValueError):
            generate(model, target, **kw)
        assert not target.exists()
    afile = tmp_path / "file"
    afile.write_text("x")
    with pytest.raises(ValueError, match="is a file"):
        generate(model, afile, functions=("approx_map",))
    assert afile.read_text() == "x"


# ---------------------------------------------------------------------------- CLI
def _cli(args, capsys):
    from slipcas.cli import main

    try:
        code = main(["codegen", *args])
    except SystemExit as e:  # argparse's own errors
        code = e.code
    return code, capsys.readouterr()


BAD_CLI = [
    (["--functions", "approx_map,nope"], "--functions"),
    (["--functions", ","], "--functions"),
    (["--gain", "3"], "--gain"),
    (["--gain", "nan"], "--gain"),
    (["--max-rel-step", "0"], "--max-rel-step"),
    (["--tau-max", "-1"], "--tau-max"),
    (["--tau-max", "inf"], "--tau-max"),
    (["--t-f-min", "0.5", "--t-f-max", "0.1"], "--t-f-min"),
    (["--theta-min", "-2"], "--theta-min"),
    (["--latch-margin", "0.01"], "--latch-margin"),  # slip only
    (["--fallback-control", "0", "0"], "--fallback-control"),
    (["--fallback-control", "2", "0", "0.1"], "--fallback-control"),
    (["--fallback-control", "0", "0", "-1"], "--fallback-control"),
    (["--k", "-5"], "--k"),
    (["--d", "-1"], "--d"),
    (["--mass", "0"], "--mass"),
]


@pytest.mark.parametrize("extra,name", BAD_CLI)
def test_cli_bad_argument_exits_2_naming_it_and_writes_nothing(tmp_path, capsys, extra, name):
    out = tmp_path / "c"
    code, cap = _cli(["--model", "tdslip", "--out", str(out), *extra], capsys)
    assert code == 2
    err = cap.err.strip()
    assert len(err.splitlines()) == 1 and name in err and "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_cli_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "f.c"
    f.write_text("x")
    for out in (f, f / "sub"):
        code, cap = _cli(["--model", "slip", "--out", str(out), "--functions", "approx_map"], capsys)
        assert code == 2 and "--out" in cap.err and "file" in cap.err
    assert f.read_text() == "x" and list(tmp_path.iterdir()) == [f]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_cli_out_read_only(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        code, cap = _cli(["--model", "slip", "--out", str(ro / "c"), "--functions", "approx_map"], capsys)
        assert code == 2 and "--out" in cap.err
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


def test_cli_limits_and_fallback_reach_the_export(tmp_path, capsys):
    out = tmp_path / "td"
    code, cap = _cli(["--model", "tdslip", "--out", str(out), "--functions", "deadbeat", "--tau-max", "15",
                      "--t-f-max", "0.25", "--fallback-control", "-0.3", "0", "0.12", "--k", "5000",
                      "--d", "7"], capsys)
    assert code == 0, cap.err
    header = re.sub(r"\s*\n\s*\*\s*", " ", (out / "slipcas_tdslip.h").read_text())  # unwrap comments
    assert "|tau0| <= 15 N m" in header and "t_f in [0.02, 0.25] s" in header
    assert "fallback [-0.3, 0, 0.12]" in header
    example = (out / "example_main.c").read_text()
    assert "p_true[2] = {5000.0, 7.0}" in example
    # the deadbeat Function itself carries the limit and the fallback: a goal that needs
    # more than 15 N m is refused and answered with the fallback
    from slipcas.codegen import build_exports
    from slipcas.control.deadbeat.limits import DeadbeatLimits
    from slipcas.control.deadbeat.solver import DeadbeatStatus

    e = build_exports(slipcas.TdSlip(), ["deadbeat"], limits=DeadbeatLimits(tau_max=15.0),
                      fallback_control=[-0.3, 0.0, 0.12])[0]
    u, s = e.function([0.3, 1.5], [0.3, 2.0], [4800.0, 9.0])  # needs tau0 = 17.8 N m
    assert int(s) == DeadbeatStatus.LIMITS
    np.testing.assert_array_equal(np.asarray(u).ravel(), [-0.3, 0.0, 0.12])


def test_cli_help_states_units(capsys):
    code, cap = _cli(["--help"], capsys)
    assert code == 0
    text = " ".join(cap.out.split())
    for piece in ("--tau-max", "[N m]", "--t-f-min", "[s]", "--theta-min", "[rad]", "--rho-min", "[m]",
                  "--fallback-control", "--k", "[N/m]", "--d", "[N s/m]"):
        assert piece in text, piece


# ---------------------------------------------------------------------------- slow: every subset
SUBSETS = [
    ("approx_map", "hop_stride"),
    ("approx_map",),
    ("approx_jac_p",),
    ("deadbeat",),
    ("adaptive_update",),
    ("hop_stride",),
    ("hop_jac_theta",),
    ("deadbeat", "adaptive_update"),
    ("deadbeat", "adaptive_update", "approx_map"),
    ("approx_jac_p", "adaptive_update", "hop_jac_theta"),
    ("exact_map",),
    ("exact_map", "deadbeat", "adaptive_update"),
]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["slip", "tdslip"])
def test_every_subset_builds_and_runs(tmp_path, name):
    """One folder, re-exported with each subset in turn: each builds with its own
    Makefile, links, and its example runs to status 0 on its own inputs."""
    model = slipcas.Slip() if name == "slip" else slipcas.TdSlip(m=3.0)
    out = tmp_path / "c"
    for subset in SUBSETS:
        gen = generate(model, out, functions=subset)
        _make(out, "all", "lib")
        got = _run_example(out)
        for key in subset:
            status = got.get(f"{key}_status") or got.get(
                {"deadbeat": "deadbeat_status", "adaptive_update": "update_status"}.get(key, ""), ["?"])
            assert status == ["0"], (subset, key, got)
        assert {p.name for p in out.iterdir() if p.suffix in (".c", ".h", ".md", ".txt")} | {"Makefile"} >= \
            {f.name for f in gen.files}
