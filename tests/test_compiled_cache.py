"""The compiled-library cache (issue 12, point 1): real concurrent processes on one cache
folder (on the filesystem of TMPDIR and on /dev/shm), a truncated library, a full disk,
folder permissions, thread-safe evaluation, shape checks, normalised keys and model
constants that cannot go stale.

Every expected value is computed independently with numpy from the closed form of the
small test Function. Tests of the cache itself build in a fresh folder each; the others
use the session's folder (tests/conftest.py).
"""
from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(
    not any(__import__("shutil").which(c) for c in ("cc", "gcc")), reason="needs a C compiler"
)

#: builds the test Function in the parent and in child processes alike
FUNCTION_SRC = textwrap.dedent(
    """
    import casadi as ca

    def make(name="cache_probe", terms=8):
        x = ca.SX.sym("X", 2)
        u = ca.SX.sym("u", 3)
        p = ca.SX.sym("p", 2)
        y = ca.vertcat(ca.sin(x[0]) * p[0] + u[0] * u[1], ca.cos(x[1]) * p[1] - u[2])
        for j in range(terms):  # more terms: a longer call and a bigger library
            y = y + ca.vertcat(ca.sin((j + 1) * x[1]), ca.cos((j + 1) * x[0])) * 1e-3
        return ca.Function(name, [x, u, p], [y], ["X", "u", "p"], ["y"])
    """
)
_ns: dict = {}
exec(FUNCTION_SRC, _ns)
make_function = _ns["make"]


def expected(X, u, p, terms=8):
    X, u, p = (np.asarray(a, dtype=float) for a in (X, u, p))
    j = np.arange(1, terms + 1)
    return np.array([np.sin(X[0]) * p[0] + u[0] * u[1] + 1e-3 * np.sin(j * X[1]).sum(),
                     np.cos(X[1]) * p[1] - u[2] + 1e-3 * np.cos(j * X[0]).sum()])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh cache folder (not yet created) for this test."""
    folder = tmp_path / "libs"
    monkeypatch.setenv("SLIPCAS_CACHE", str(folder))
    return folder


def _counting_compiler(folder: Path, delay: float) -> tuple[Path, Path]:
    """A ``CC`` that logs each call, waits ``delay`` s (so concurrent builds overlap), then
    runs gcc."""
    log = folder / "cc.log"
    cc = folder / "cc.sh"
    cc.write_text(f'#!/bin/sh\necho "$$" >> "{log}"\nsleep {delay}\nexec gcc "$@"\n')
    cc.chmod(0o755)
    return cc, log


CHILD = FUNCTION_SRC + textwrap.dedent(
    """
    import math, os, sys, time
    from pathlib import Path
    from slipcas.backends.compiled import NativeFunction
    Path(sys.argv[1] + ".ready").touch()
    while not os.path.exists(sys.argv[2]):
        time.sleep(0.005)
    nf = NativeFunction(make())
    worst = 0.0
    for i in range(3000):
        X, u, p = [1.0 + i * 1e-4, 0.5], [0.1, 0.2, 0.3], [2.0, 3.0]
        y = nf(X, u, p)[0]
        ref = math.sin(X[0]) * p[0] + u[0] * u[1] + sum(math.sin((j + 1) * X[1]) * 1e-3 for j in range(8))
        worst = max(worst, abs(y[0] - ref))
    print("OK", worst)
    """
)


def _cache_roots():
    roots = [pytest.param("tmpdir", id="tmpdir-filesystem")]
    roots.append(pytest.param("shm", id="dev-shm",
                              marks=pytest.mark.skipif(not os.access("/dev/shm", os.W_OK),
                                                       reason="no writable /dev/shm")))
    return roots


@pytest.mark.parametrize("where", _cache_roots())
def test_two_processes_build_one_library_and_both_load_it(where, tmp_path):
    """Two real processes start building the same library at the same instant into one
    cache folder: one compiles, the other waits for it; both load and evaluate it
    correctly. (At a196c83 both compiled, and on /dev/shm one copied the library over the
    file the other had loaded: segfault.)"""
    import tempfile

    if where == "shm":
        base = Path(tempfile.mkdtemp(prefix="slipcas-test-", dir="/dev/shm"))
    else:
        base = tmp_path
    try:
        folder = base / "libs"
        cc, log = _counting_compiler(tmp_path, delay=0.5)
        go = tmp_path / "go"
        env = dict(os.environ, SLIPCAS_CACHE=str(folder), CC=str(cc))
        script = tmp_path / "child.py"
        script.write_text(CHILD)
        procs = [subprocess.Popen([sys.executable, str(script), str(tmp_path / f"c{i}"), str(go)], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(2)]
        deadline = time.time() + 60
        while not all((tmp_path / f"c{i}.ready").exists() for i in range(2)):
            assert time.time() < deadline, "children did not start"
            assert all(p.poll() is None for p in procs), [p.communicate() for p in procs]
            time.sleep(0.01)
        go.touch()
        outs = [p.communicate(timeout=120) for p in procs]
        for p, (out, err) in zip(procs, outs):
            assert p.returncode == 0, f"rc {p.returncode}: {err[-2000:]}"
            assert out.startswith("OK"), out
            assert float(out.split()[1]) < 1e-12
        builds = log.read_text().split()
        assert len(builds) == 1, f"{len(builds)} compiler runs for one library"
        libs = sorted(folder.glob("*.so"))
        assert len(libs) == 1
        rec = json.loads((folder / (libs[0].name + ".sha256")).read_text())
        assert rec["size"] == libs[0].stat().st_size
        assert not list(folder.glob(".build-*")), "temporary build folders left behind"
    finally:
        if where == "shm":
            __import__("shutil").rmtree(base, ignore_errors=True)


def test_truncated_library_is_rebuilt_never_loaded(cache, tmp_path):
    """A library cut short under its final name (as a full disk left it) is detected by its
    record, rebuilt and then loaded: a fresh process evaluates correctly, rc 0. (At a196c83
    the truncated file was loaded: crash or OSError.)"""
    from slipcas.backends.compiled import build_library

    lib = build_library(make_function())  # build only: this process never maps the file
    full = lib.read_bytes()
    with open(lib, "r+b") as fh:
        fh.truncate(4096)
    cc, log = _counting_compiler(tmp_path, delay=0.0)
    code = FUNCTION_SRC + textwrap.dedent(
        """
        from slipcas.backends.compiled import NativeFunction
        print(*NativeFunction(make())([1.0, 0.5], [0.1, 0.2, 0.3], [2.0, 3.0])[0])
        """
    )
    r = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, CC=str(cc)), capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, f"rc {r.returncode}: {r.stderr[-2000:]}"
    got = np.array(r.stdout.split(), dtype=float)
    np.testing.assert_allclose(got, expected([1.0, 0.5], [0.1, 0.2, 0.3], [2.0, 3.0]), rtol=0, atol=1e-14)
    assert len(log.read_text().split()) == 1, "the truncated library was not rebuilt"
    assert lib.stat().st_size == len(full)


def test_damaged_or_unrecorded_library_is_not_trusted(cache):
    """Same size but one byte flipped, or no record at all (a library of an older slipcas
    or a half-finished copy): not OK, and the next build replaces it."""
    from slipcas.backends.compiled import build_library, library_ok, record_path

    f = make_function("cache_probe_flip")
    lib = build_library(f)
    assert library_ok(lib)
    data = bytearray(lib.read_bytes())
    data[len(data) // 2] ^= 0xFF
    tmp = lib.with_name("x.tmp")
    tmp.write_bytes(bytes(data))
    os.replace(tmp, lib)  # a new inode, as another writer would leave it
    assert not library_ok(lib)
    build_library(f)
    assert library_ok(lib)
    record_path(lib).unlink()
    assert not library_ok(lib)
    assert library_ok(build_library(f))


def _mount_tiny_tmpfs(where: Path, size: str) -> bool:
    where.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size},mode=0700", "tmpfs", str(where)],
                       capture_output=True)
    return r.returncode == 0


def test_full_disk_leaves_no_library_under_its_final_name(tmp_path, monkeypatch):
    """A cache on a 64 KiB filesystem that cannot hold the library: the build fails with a
    clear error naming the full disk and nothing is left under the library's final name,
    so later runs cannot load a stub (at a196c83 the cross-filesystem copy left a partial
    ``.so`` that crashed every later run with "Bus error")."""
    from slipcas.backends.compiled import library_path

    mnt = tmp_path / "tiny"
    if os.geteuid() != 0 or not _mount_tiny_tmpfs(mnt, "64k"):
        pytest.skip("cannot mount a tmpfs here (needs root); see the simulated variant below")
    try:
        monkeypatch.setenv("SLIPCAS_CACHE", str(mnt / "libs"))
        f = make_function("cache_probe_big", terms=1500)  # library of a few hundred KB
        from slipcas.backends.compiled import NativeFunction

        with pytest.raises((RuntimeError, OSError)) as info:
            NativeFunction(f)
        lib = library_path(f)
        assert not lib.exists(), f"{lib.name} left under its final name ({lib.stat().st_size} bytes)"
        assert not list(lib.parent.glob(".build-*")), "temporary build folder left on the full disk"
        import slipcas

        assert isinstance(info.value, slipcas.CompileError), repr(info.value)
        assert "cache_probe_big" in str(info.value) and "disk is full" in str(info.value)
        with pytest.raises(slipcas.CompileError):  # and again, still no stub to load
            NativeFunction(f)
        assert not lib.exists()
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_failed_record_write_leaves_no_library(cache, monkeypatch):
    """Simulated disk full while writing the record (runs without root): no library under
    the final name, the error says so, and a later build succeeds."""
    import errno

    import slipcas.backends.compiled as compiled

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    f = make_function("cache_probe_record")
    with monkeypatch.context() as mp:
        mp.setattr(compiled.json, "dump", full)
        with pytest.raises(compiled.CompileError, match="disk is full"):
            compiled.build_library(f)
    assert not compiled.library_path(f).exists()
    assert compiled.library_ok(compiled.build_library(f))


@pytest.mark.parametrize("mode", [0o777, 0o775, 0o757])
def test_cache_folder_writable_by_others_is_refused(cache, mode):
    """Loading a library runs its code: a cache folder the group or others can write to is
    refused with a message naming the folder and the fix."""
    import slipcas

    cache.mkdir()
    os.chmod(cache, mode)
    with pytest.raises(PermissionError, match=r"writable by .*chmod go-w") as info:
        from slipcas.backends.compiled import NativeFunction

        NativeFunction(make_function("cache_probe_perm"))
    assert isinstance(info.value, slipcas.SlipcasError)
    assert str(cache) in str(info.value)
    assert not list(cache.glob("*.so"))


def test_cache_built_under_a_group_writable_umask_is_accepted(cache):
    """With umask 002 (common with per-user groups) the folder, library and record are
    still created private or read-only for others, so the cache accepts its own files."""
    from slipcas.backends.compiled import build_library, cache_dir, library_ok, record_path

    old = os.umask(0o002)
    try:
        lib = build_library(make_function("cache_probe_umask"))
    finally:
        os.umask(old)
    assert library_ok(lib)
    for path in (cache_dir(), lib, record_path(lib)):
        assert not path.stat().st_mode & 0o022, f"{path} is group/other-writable"


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="chown needs root")
def test_cache_folder_or_library_of_another_user_is_refused(cache):
    from slipcas.backends.compiled import build_library

    cache.mkdir(mode=0o700)
    f = make_function("cache_probe_owner")
    lib = build_library(f)
    os.chown(lib, 65534, 65534)
    with pytest.raises(PermissionError, match="belongs to"):
        build_library(f)
    os.chown(lib, 0, 0)
    os.chown(cache, 65534, 65534)
    with pytest.raises(PermissionError, match="belongs to"):
        build_library(f)


def test_default_cache_folder_is_created_private(tmp_path, monkeypatch):
    from slipcas.backends.compiled import cache_dir

    monkeypatch.delenv("SLIPCAS_CACHE", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    folder = cache_dir()
    assert folder == tmp_path / ".cache" / "slipcas"
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700


def test_native_function_is_thread_safe():
    """One instance shared by several threads (as the model cache shares it between
    controllers): every result matches the closed form. At a196c83 the threads wrote into
    the same buffers while another thread's call ran (ctypes releases the GIL)."""
    from slipcas.backends.compiled import NativeFunction

    nf = NativeFunction(make_function("cache_probe_threads", terms=200))
    bad: list = []

    def work(t):
        rng = np.random.default_rng(t)
        for _ in range(600):
            X, u, p = rng.uniform(0.5, 2.0, 2), rng.uniform(-1, 1, 3), rng.uniform(1, 5, 2)
            y = nf(X, u, p)[0]
            ref = expected(X, u, p, terms=200)
            if not np.allclose(y, ref, rtol=0, atol=1e-12):
                bad.append((t, X, y, ref))

    threads = [threading.Thread(target=work, args=(t,)) for t in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not bad, f"{len(bad)} of 2400 results wrong, e.g. {bad[0]}"


@pytest.mark.parametrize("args, name, shape", [
    (([1.5], [0.1, 0.2, 0.3], [2.0, 3.0]), "X", r"\(2,\)"),
    (([1.0, 0.5], 0.1, [2.0, 3.0]), "u", r"\(3,\)"),
    (([1.0, 0.5], [0.1, 0.2, 0.3], [2.0, 3.0, 4.0]), "p", r"\(2,\)"),
    (([1.0, 0.5], [0.1, 0.2, 0.3], np.ones((2, 2))), "p", r"\(2,\)"),
    ((["a", "b"], [0.1, 0.2, 0.3], [2.0, 3.0]), "X", r"\(2,\)"),
    ((np.array([1.5]), np.zeros(3), np.ones(2)), "X", r"\(2,\)"),  # float arrays take a fast path ...
    ((np.ones(2), np.zeros(4), np.ones(2)), "u", r"\(3,\)"),  # ... only when their length is right
])
def test_native_function_checks_input_shapes(args, name, shape):
    """No broadcasting: ``nf([1.5], u, p)`` used to run with X = [1.5, 1.5]."""
    from slipcas.backends.compiled import NativeFunction

    nf = NativeFunction(make_function("cache_probe_shapes"))
    with pytest.raises(ValueError, match=rf"input {name} must .*{shape}"):
        nf(*args)
    np.testing.assert_allclose(nf(np.array([[1.0], [0.5]]), (0.1, 0.2, 0.3), np.array([2.0, 3.0]))[0],
                               expected([1.0, 0.5], [0.1, 0.2, 0.3], [2.0, 3.0]), rtol=0, atol=1e-14)
    # the fast path (1-D float64 arrays) and the converted one (int, float32, lists) agree
    fast = nf(np.array([1.0, 2.0]), np.array([0.0, 1.0, -1.0]), np.array([2.0, 3.0]))[0]
    slow = nf(np.array([1, 2]), np.array([0.0, 1.0, -1.0], dtype=np.float32), [2, 3])[0]
    np.testing.assert_array_equal(fast, slow)


def test_equal_map_options_share_one_function(slip):
    """``{}`` and the defaults written out are the same map: one predictor Function (so
    one NativeFunction and one library), not two."""
    from slipcas.control.adaptive.controller import predictor_function

    assert predictor_function(slip, "exact") is predictor_function(slip, "exact", steps=8)
    assert predictor_function(slip, "exact") is predictor_function(slip, "exact", steps=8, looped=False)
    assert predictor_function(slip, "approx") is predictor_function(slip, "approx", gamma=2.0, iterations=3)
    assert predictor_function(slip, "approx") is not predictor_function(slip, "approx", gamma=3.0)


def test_model_constants_cannot_go_stale():
    """``slip.m = 2`` used to leave the cached maps computing with m = 1."""
    import slipcas

    for model in (slipcas.Slip(), slipcas.TdSlip()):
        f = model.approx_map()
        consts = {c: getattr(model, c) for c in ("m", "rho0", "g")}
        for name in consts:
            with pytest.raises(AttributeError, match="new model"):
                setattr(model, name, 2.0)
            with pytest.raises(AttributeError):
                delattr(model, name)
        assert {c: getattr(model, c) for c in consts} == consts
        assert model.approx_map() is f
        other = type(model)(m=2 * model.m)
        assert other.m == 2 * model.m and other.approx_map() is not f


def test_controller_on_unsafe_cache_falls_back_loudly(cache):
    """``compiled="auto"`` does not load from a folder others can write to: it warns and
    runs the VM; ``compiled=True`` raises the refusal itself. (A fresh model: one that
    already holds the compiled predictor in memory keeps using it.)"""
    import slipcas
    from slipcas.control import AdaptiveController

    slip = slipcas.Slip()

    cache.mkdir()
    os.chmod(cache, 0o777)
    with pytest.warns(RuntimeWarning, match="writable by"):
        ctl = AdaptiveController(slip, [1400.0, 9.0], predictor="approx", compiled="auto")
    assert ctl.backend == "vm"
    with pytest.raises(PermissionError, match="writable by"):
        AdaptiveController(slip, [1400.0, 9.0], predictor="approx", compiled=True)


@pytest.mark.slow
@pytest.mark.skipif(not os.access("/dev/shm", os.W_OK), reason="no writable /dev/shm")
def test_two_processes_compile_the_real_exact_map_on_dev_shm(tmp_path):
    """The reported case with a real map: two processes compile the exact SLIP map (looped
    form, a few seconds of gcc) into one cache on /dev/shm and evaluate it; both agree with
    the CasADi VM to 1e-12 and the compiler ran once."""
    import shutil
    import tempfile

    base = Path(tempfile.mkdtemp(prefix="slipcas-test-", dir="/dev/shm"))
    try:
        cc, log = _counting_compiler(tmp_path, delay=0.5)
        code = textwrap.dedent(
            """
            import sys, numpy as np, slipcas
            from slipcas.backends.compiled import NativeFunction
            m = slipcas.Slip()
            f = m.exact_map(looped=True)
            nf = NativeFunction(f)
            worst = 0.0
            for z in np.linspace(1.3, 1.7, 40):
                args = ([z, 2.0], [-0.2, 0.97, 1.0], [1400.0, 9.0])
                a = nf(*args)[0]
                b = np.asarray(f(*args)[0]).ravel()
                worst = max(worst, float(np.max(np.abs(a - b))))
            print("OK", worst)
            """
        )
        env = dict(os.environ, SLIPCAS_CACHE=str(base / "libs"), CC=str(cc))
        procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for _ in range(2)]
        outs = [p.communicate(timeout=600) for p in procs]
        for p, (out, err) in zip(procs, outs):
            assert p.returncode == 0, f"rc {p.returncode}: {err[-2000:]}"
            assert out.startswith("OK") and float(out.split()[1]) < 1e-12, out
        assert len(log.read_text().split()) == 1
    finally:
        shutil.rmtree(base, ignore_errors=True)
