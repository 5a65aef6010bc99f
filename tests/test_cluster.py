"""Studies on a real Dask cluster (``dask scheduler`` + two ``dask worker`` processes on
127.0.0.1, each worker with its own HOME and SLIPCAS_CACHE), the flags' safety checks, and
the shipping of compiled libraries. The reference of every cluster result is the same
command on a local process pool (or in one process): the outputs must be byte-identical."""
from __future__ import annotations

import hashlib
import json
import socket

import pytest

from slipcas.cli import main

pytest.importorskip("distributed")
from _dask_cluster import LocalDask, stop  # noqa: E402

STUDY = ["study", "--model", "slip", "--size", "smoke", "--chunk-size", "4", "--quiet", "--no-figures"]
ROBUST = ["robustness", "--model", "slip", "--axes", "encoder", "--strides", "6", "--no-figure"]


@pytest.fixture(scope="module")
def dask2(tmp_path_factory):
    with LocalDask(tmp_path_factory.mktemp("dask2")).running() as c:
        yield c


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The study and the robustness study on the local process pool."""
    root = tmp_path_factory.mktemp("reference")
    assert main([*STUDY, "--out", str(root / "study"), "--jobs", "2"]) == 0
    assert main([*ROBUST, "--out", str(root / "robust"), "--jobs", "2"]) == 0
    return root


# ---------------------------------------------------------------- refusals, no traffic
def _no_network(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError(f"a name was resolved or a connection made: {a}")

    monkeypatch.setattr(socket, "getaddrinfo", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(socket.socket, "connect", refuse)


COMMANDS = {
    "study": ["study", "--model", "slip", "--size", "smoke", "--quiet"],
    "robustness": ["robustness", "--model", "slip", "--axes", "noise"],
    "viability": ["analyze", "viability", "--energy", "25", "--z", "1", "1.2", "3", "--theta", "-0.4", "-0.2", "3"],
    "basin": ["analyze", "basin", "--z", "1.4", "1.5", "2", "--ydot", "1.9", "2.1", "2"],
    "table": ["table", "--model", "slip"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_remote_tcp_refused_before_any_connection(command, tmp_path, monkeypatch, capsys):
    _no_network(monkeypatch)
    monkeypatch.chdir(tmp_path)
    code = main([*COMMANDS[command], "--scheduler", "tcp://scheduler.invalid:8786"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "refusing --scheduler tcp://scheduler.invalid:8786" in err and "pickles" in err
    assert "--insecure" in err and "--tls-ca-file" in err
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("argv, words", [
    (["--scheduler", "tls://127.0.0.1:1"], ["--tls-ca-file", "--tls-cert", "--tls-key"]),
    (["--scheduler", "tcp://127.0.0.1:1", "--tls-ca-file", __file__, "--tls-cert", __file__, "--tls-key", __file__],
     ["need a tls://"]),
    (["--insecure"], ["need --scheduler"]),
    (["--scheduler", "tcp://127.0.0.1:1", "--executor", "process"], ["--executor dask"]),
    (["--scheduler", "ucx://127.0.0.1:1"], ["tcp:// or tls://"]),
    (["--scheduler", "tcp://127.0.0.1:port"], ["port must be a number"]),
    (["--tls-cert", "missing.pem"], ["--tls-cert", "does not exist"]),
])
def test_bad_cluster_flags_one_line(argv, words, tmp_path, monkeypatch, capsys):
    _no_network(monkeypatch)
    monkeypatch.chdir(tmp_path)
    code = main([*COMMANDS["study"], *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    for w in words:
        assert w in err


def test_loopback_is_read_from_the_text():
    from slipcas.cluster import InsecureScheduler, check_scheduler, is_loopback, split_address

    for host in ("127.0.0.1", "127.9.8.7", "::1", "localhost", "LOCALHOST"):
        assert is_loopback(host), host
    for host in ("10.0.0.1", "128.0.0.1", "0.0.0.0", "localhost.invalid", "127.0.0.1.invalid", "::2", "::ffff:1"):
        assert not is_loopback(host), host
    assert split_address("tcp://[::1]:8786") == ("tcp", "::1", "8786")
    assert split_address("tls://node7.invalid:8786") == ("tls", "node7.invalid", "8786")
    assert check_scheduler("tcp://[::1]:8786") == "tcp://[::1]:8786"
    assert check_scheduler("tcp://node7.invalid:8786", insecure=True)  # allowed, nothing contacted
    with pytest.raises(InsecureScheduler, match="pickles"):
        check_scheduler("tcp://10.1.2.3:8786")


def test_run_study_refuses_remote_address_before_writing(tmp_path, monkeypatch):
    from slipcas.cluster import InsecureScheduler
    from slipcas.control.studies.montecarlo import run_study

    _no_network(monkeypatch)
    with pytest.raises(InsecureScheduler, match="pickles"):
        run_study("slip", "smoke", out=tmp_path / "s", executor="tcp://scheduler.invalid:8786", progress=False)
    assert not (tmp_path / "s").exists()
    with pytest.raises(ValueError, match="executor must be"):
        run_study("slip", "smoke", out=tmp_path / "t", executor=42, progress=False)


# ---------------------------------------------------------------- shipped libraries
@pytest.fixture
def small_library(tmp_path, monkeypatch):
    """A small compiled Function in a private client cache: (function, library path)."""
    import casadi as ca

    from slipcas.backends.compiled import build_library, compiler

    try:
        compiler()
    except RuntimeError:
        pytest.skip("no C compiler")
    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / "client_cache"))
    x = ca.SX.sym("x", 2)
    f = ca.Function("ship_probe", [x], [ca.sin(x) * 3 + x[0]])
    return f, build_library(f)


def test_install_library_checks_hash_name_and_format(small_library, tmp_path, monkeypatch, capsys):
    from slipcas.backends.compiled import install_library, library_ok, record_path
    from slipcas.cluster import install_shipped
    from slipcas.errors import CompileError

    f, lib = small_library
    data = lib.read_bytes()
    sha = hashlib.sha256(data).hexdigest()
    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / "worker_cache"))
    target = tmp_path / "worker_cache" / lib.name
    with pytest.raises(CompileError, match="SHA-256"):
        install_library(lib.name, data[:-1] + b"x", sha)
    assert not target.exists()
    with pytest.raises(CompileError, match="not the name"):
        install_library("../evil_0123456789abcdef.so", data, sha)
    with pytest.raises(CompileError, match="not a shared library"):
        install_library(lib.name, b"#!/bin/sh\n", hashlib.sha256(b"#!/bin/sh\n").hexdigest())
    assert not target.exists() and not record_path(target).exists()
    path, new = install_library(lib.name, data, sha, "ship_probe")
    assert new and path == target and library_ok(path)
    assert json.loads(record_path(path).read_text())["shipped"] is True
    assert install_library(lib.name, data, sha) == (path, False)  # already there: kept
    # a worker of another CPU/platform installs nothing and says why
    path.unlink()
    entry = dict(file=lib.name, function="ship_probe", sha256=sha, data=data, host="00000000", machine="riscv64")
    assert install_shipped([entry], where="worker X") == []
    assert "another platform" in capsys.readouterr().err and not path.exists()


def _worker_has(path_name: str):
    from slipcas.backends.compiled import cache_dir, library_ok, record_path

    lib = cache_dir() / path_name
    return str(cache_dir()), library_ok(lib), library_ok(lib) and json.loads(record_path(lib).read_text()).get("shipped")


def _evaluate_probe(f):
    from slipcas.backends.compiled import NativeFunction

    return [float(v) for v in NativeFunction(f)([0.5, 1.0])[0]]


def test_shipped_library_installed_on_every_worker(dask2, small_library):
    from slipcas.cluster import ship_compiled

    f, lib = small_library
    with dask2.client() as client:
        assert ship_compiled(client) >= 1
        seen = client.run(_worker_has, lib.name)
        assert len(seen) == 2
        caches = {c for c, _, _ in seen.values()}
        assert len(caches) == 2 and all(str(dask2.root) in c for c in caches)  # each worker its own cache
        assert all(ok and shipped for _, ok, shipped in seen.values())
        got = client.gather([client.submit(_evaluate_probe, f, pure=False, workers=[w]) for w in seen])
        want = [float(v) for v in f([0.5, 1.0]).full().ravel()]
        assert all(g == pytest.approx(want, rel=1e-15) for g in got)
        # a worker that joins later (a restarted machine) gets them too
        late = dask2.add_worker(2)
        try:
            client.wait_for_workers(3, timeout=60)
            new = [a for a in client.scheduler_info()["workers"] if a not in seen]
            assert len(new) == 1
            assert client.run(_worker_has, lib.name, workers=new)[new[0]][1:] == (True, True)
        finally:
            stop(late)
            dask2.workers.remove(late)
    for i in range(3):
        assert "slipcas: compiling ship_probe" not in dask2.log(i)
        assert "installed" in dask2.log(i) and "SHA-256 checked" in dask2.log(i)


# ---------------------------------------------------------------- the commands on the cluster
def test_study_on_cluster_is_byte_identical(dask2, reference, tmp_path, capsys):
    out = tmp_path / "study"
    assert main([*STUDY, "--out", str(out), "--scheduler", dask2.address]) == 0
    assert (out / "table.txt").read_bytes() == (reference / "study" / "table.txt").read_bytes()
    assert (out / "table.csv").read_bytes() == (reference / "study" / "table.csv").read_bytes()
    rows = sorted((out / "runs.csv").read_text().splitlines()[1:])
    assert rows == sorted((reference / "study" / "runs.csv").read_text().splitlines()[1:])


@pytest.mark.slow  # 12-26 s, most of it starting the LocalCluster
def test_study_on_local_dask_cluster(reference, tmp_path):
    out = tmp_path / "study"
    assert main([*STUDY, "--out", str(out), "--executor", "dask", "--jobs", "2"]) == 0
    assert (out / "table.txt").read_bytes() == (reference / "study" / "table.txt").read_bytes()


def test_robustness_on_cluster_is_byte_identical(dask2, reference, tmp_path, capsys):
    out = tmp_path / "robust"
    capsys.readouterr()
    assert main([*ROBUST, "--out", str(out), "--scheduler", dask2.address]) == 0
    printed = capsys.readouterr().out
    assert (out / "robustness.csv").read_bytes() == (reference / "robust" / "robustness.csv").read_bytes()
    assert (out / "robustness.json").read_bytes() == (reference / "robust" / "robustness.json").read_bytes()
    assert "encoder" in printed


@pytest.mark.slow  # the study and the robustness study on the cluster stay in the default set
def test_table_viability_basin_on_cluster_match_one_process(dask2, tmp_path, capsys):
    import numpy as np

    table = ["table", "--model", "slip", "--map", "approx", "--z", "1.3", "1.6", "2", "--ydot", "1.5", "2.5", "2",
             "--z-goal", "1.3", "1.6", "2", "--ydot-goal", "1.5", "2.5", "2", "--quiet"]
    assert main([*table, "--out", str(tmp_path / "one.csv")]) == 0
    assert main([*table, "--out", str(tmp_path / "dask.csv"), "--scheduler", dask2.address]) == 0
    assert (tmp_path / "one.csv").read_bytes() == (tmp_path / "dask.csv").read_bytes()
    via = ["analyze", "viability", "--backend", "vm", "--energy", "25", "--z", "1.0", "1.3", "4", "--theta", "-0.5",
           "-0.2", "3", "--quiet"]
    basin = ["analyze", "basin", "--map", "approx", "--z", "1.45", "1.55", "2", "--ydot", "1.9", "2.1", "2",
             "--strides", "3", "--tol", "0.02", "--quiet"]  # 4/4 converge; final errors compared bit for bit
    for name, argv in (("viability", via), ("basin", basin)):
        assert main([*argv, "--out", str(tmp_path / f"{name}_one")]) == 0
        assert main([*argv, "--out", str(tmp_path / f"{name}_dask"), "--scheduler", dask2.address]) == 0
        a = np.load(tmp_path / f"{name}_one" / f"{name}.npz", allow_pickle=False)
        b = np.load(tmp_path / f"{name}_dask" / f"{name}.npz", allow_pickle=False)
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            if k == "__meta__":  # the same but for the time taken
                ma, mb = json.loads(str(a[k])), json.loads(str(b[k]))
                ma.pop("seconds", None), mb.pop("seconds", None)
                assert ma == mb
                continue
            if a[k].dtype.kind in "fc":
                np.testing.assert_array_equal(a[k], b[k], err_msg=f"{name}.{k}")
            else:
                assert np.array_equal(a[k], b[k]), f"{name}.{k}"
