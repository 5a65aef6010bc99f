"""The gallery's one-job examples run headless, write their figure, pass their own checks,
and print the numbers checked here against values typed in this file (the thesis' robot,
the simulation's settings): a wrong model, unit or reader fails here even if an example's
own check were loosened.  The examples that take longer than about 10 s (a 9 x 9 basin, a
running identification, a robustness study, a Dask cluster) are in the slow set; every
example also runs in the documentation build (tests/test_docs.py, slow)."""
from __future__ import annotations

import re

import pytest
from _examples import EXAMPLES, PNG_MAGIC, run_example

#: thesis Table 4.2: the robot the identification examples simulate (N/m, N s/m, kg)
ROBOT = {"k": 2350.0, "d": 6.09, "m": 2.58}


def run(name, tmp_path, capsys) -> str:
    out = tmp_path / f"{name}.png"
    code, printed = run_example(name, str(out), capsys=capsys)
    assert code == 0 and printed.splitlines()[-1] == "OK", printed[-3000:]
    assert out.read_bytes()[:8] == PNG_MAGIC
    return printed


def numbers(pattern: str, text: str) -> list[float]:
    m = re.search(pattern, text, re.MULTILINE)
    assert m, (pattern, text[-2000:])
    return [float(g) for g in m.groups()]


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_identify_raw_csv(tmp_path, capsys):
    text = run("identify_raw_csv", tmp_path, capsys)
    for name, truth in ROBOT.items():
        (est,) = numbers(rf"^{name} = (\S+) \(truth", text)
        assert est == pytest.approx(truth, rel=0.01)
    assert re.search(r"^\d+ strides in 3 drops", text, re.MULTILINE)


def test_identify_rosbag(tmp_path, capsys):
    pytest.importorskip("rosbags")
    text = run("identify_rosbag", tmp_path, capsys)
    assert "ROS 2 bag (MCAP), stamps from the header" in text
    for name, truth in ROBOT.items():
        bag, csv = numbers(rf"^{name}: bag (\S+), CSV (\S+) ", text)
        assert bag == pytest.approx(csv, rel=1e-9)
        assert bag == pytest.approx(truth, rel=0.01)


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_codegen_host_loop(tmp_path, capsys):
    text = run("codegen_host_loop", tmp_path, capsys)
    (diff,) = numbers(r"C vs Python controller: max relative difference (\S+)", text)
    assert diff < 1e-8
    (z_err,) = numbers(r"last 4 apexes within (\S+) % of the goal", text)
    assert z_err < 0.1
    assert text.count("status deadbeat 0 update 0") == 16


def test_fixed_point_continuation(tmp_path, capsys):
    text = run("fixed_point_continuation", tmp_path, capsys)
    # the damped SLIP gait z = 1.5 m, ydot = 2 m/s is unstable with fixed controls
    # (analysis guide: multipliers 1.19 and 0.54)
    lam = numbers(r"multipliers (\d\.\d+)\+0\.0+j, (\d\.\d+)\+0\.0+j; scipy", text)
    assert sorted(lam) == pytest.approx([0.54, 1.19], abs=0.01)
    assert "9/9 gaits" in text


def test_viability_kernel(tmp_path, capsys):
    text = run("viability_kernel", tmp_path, capsys)
    n, total = numbers(r"viable states: (\d+) of (\d+)", text)
    assert total == 36 and 0.5 * total < n < total  # the kernel is a proper subset
    assert "energy drift" in text


def test_custom_model(tmp_path, capsys, monkeypatch):
    from slipcas.models import registry

    monkeypatch.setattr(registry, "MODELS", dict(registry.MODELS))  # the example's model leaves with the test
    text = run("custom_model", tmp_path, capsys)
    assert "'bench_slip'" in text
    (k,) = numbers(r"k_hat (\S+) N/m \(true 2400", text)
    assert k == pytest.approx(2400.0, rel=1e-3)


@pytest.mark.slow
def test_basin_of_attraction(tmp_path, capsys):
    text = run("basin_of_attraction", tmp_path, capsys)
    conv, total = numbers(r"(\d+)/(\d+) initial apexes converge", text)
    assert total == 81 and 60 < conv < 81  # some low, slow starts cannot reach the goal


@pytest.mark.slow
def test_running_gait_kd(tmp_path, capsys):
    text = run("running_gait_kd", tmp_path, capsys)
    k, = numbers(r"^k = (\S+) \(truth", text)
    d, = numbers(r"^d = (\S+) \(truth", text)
    assert k == pytest.approx(ROBOT["k"], rel=0.01) and d == pytest.approx(ROBOT["d"], rel=0.01)
    f, f_sim = numbers(r"hop frequency (\S+) Hz \(simulation (\S+) Hz\)", text)
    assert 2.5 < f < 3.5 and f == pytest.approx(f_sim, rel=0.005)


@pytest.mark.slow
def test_robustness_study(tmp_path, capsys):
    text = run("robustness_study", tmp_path, capsys)
    assert "reloaded table identical: True" in text
    assert len(re.findall(r"SSE_a \S+ % without noise", text)) == 4


@pytest.mark.slow
def test_study_dask_cluster(tmp_path, capsys):
    pytest.importorskip("distributed")
    text = run("study_dask_cluster", tmp_path, capsys)
    assert "48 runs on the cluster" in text and "the same rows as in this process: True" in text


def test_every_example_is_tested_and_titled():
    """Each script in examples/ has a test that runs it and a gallery title."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("slipcas_docs", Path(EXAMPLES).parent / "docs" / "_ext"
                                                  / "slipcas_docs.py")
    docs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(docs)
    tests = "".join(p.read_text() for p in Path(__file__).parent.glob("test_*.py"))
    names = sorted(p.stem for p in Path(EXAMPLES).glob("*.py"))
    assert len(names) >= 12
    for name in names:
        assert f'"{name}"' in tests, f"no test runs examples/{name}.py"
        assert name in docs.EXAMPLE_TITLES and f"{name}.py" in docs.EXAMPLE_ARGS, name
