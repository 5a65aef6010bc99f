"""Faults on a real Dask cluster (127.0.0.1): a worker SIGKILLed mid-study, the scheduler
killed, the client killed, two clients on one folder. The study is run by the ``slipcas``
command in a subprocess (so it can be killed); its table must be byte-identical to the
process pool's."""
from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time

import pytest

from slipcas.cli import main

pytest.importorskip("distributed")
from _dask_cluster import LocalDask, stop, with_group  # noqa: E402

STUDY = ["study", "--model", "slip", "--size", "smoke", "--chunk-size", "2", "--quiet", "--no-figures"]
CHUNKS = 8 * 4  # 16 runs per configuration in chunks of 2, four configurations


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "study"
    assert main([*STUDY, "--out", str(out), "--jobs", "1"]) == 0
    return (out / "table.txt").read_bytes()


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    """A cluster for the tests that kill no part of it."""
    with LocalDask(tmp_path_factory.mktemp("shared")).running() as c:
        yield c


@pytest.fixture
def cluster(tmp_path):
    with LocalDask(tmp_path / "cluster").running() as c:
        yield c


def _cli(args, **kw) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-m", "slipcas", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True, **kw)
    return p


@pytest.fixture
def clients():
    """CLI processes started by a test; all stopped at the end, whatever happened."""
    procs: list[subprocess.Popen] = []
    yield procs
    for p in procs:
        stop(p)


def _done(out) -> int:
    try:
        return len((out / "done.txt").read_text().splitlines())
    except FileNotFoundError:
        return 0


def _wait_chunks(out, n, proc, timeout=120.0) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        k = _done(out)
        if k >= n:
            return k
        if proc.poll() is not None:
            raise AssertionError(f"the study ended early ({proc.returncode}): {proc.stderr.read()}")
        time.sleep(0.02)
    raise AssertionError(f"fewer than {n} chunks after {timeout} s")


def _runs_done(stdout: str) -> int:
    return int(re.search(r"(\d+) runs in", stdout).group(1))


def test_worker_sigkilled_mid_study_finishes_identical(cluster, reference, tmp_path, clients):
    out = tmp_path / "study"
    p = _cli([*STUDY, "--out", str(out), "--scheduler", cluster.address])
    clients.append(p)
    done_at_kill = _wait_chunks(out, 2, p)
    with_group(cluster.workers[1], signal.SIGKILL)  # the worker and its nanny: a machine lost
    stdout, stderr = p.communicate(timeout=180)
    assert p.returncode == 0, stderr
    assert done_at_kill < CHUNKS  # killed mid-study
    assert _runs_done(stdout) == 64
    assert (out / "table.txt").read_bytes() == reference


def test_scheduler_killed_stops_with_resume_command_then_resumes(cluster, reference, tmp_path, clients):
    out = tmp_path / "study"
    p = _cli([*STUDY, "--out", str(out), "--scheduler", cluster.address])
    clients.append(p)
    _wait_chunks(out, 2, p)
    with_group(cluster.scheduler, signal.SIGKILL)
    t0 = time.monotonic()
    stdout, stderr = p.communicate(timeout=60)
    seconds = time.monotonic() - t0
    lines = stderr.strip().splitlines()
    assert p.returncode == 1, stderr
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert "lost the connection to the Dask scheduler" in lines[0] and "resume with: slipcas study" in lines[0]
    assert seconds < 30  # "within seconds": the client's futures are cancelled when the connection drops
    command = lines[0].split("resume with: ")[1]
    assert f"--scheduler {cluster.address}" in command
    saved = _done(out)
    assert 0 < saved < CHUNKS
    # the scheduler comes back at the same address with a new worker (one: the resume needs a
    # cluster there, not the old one's size); the printed command resumes
    cluster.stop()
    again = LocalDask(tmp_path / "cluster2", n_workers=1)
    again.root.mkdir()
    again.port, again.address = cluster.port, cluster.address
    try:
        again.start()
        again.wait_workers()
        argv = shlex.split(command)[1:]
        r = subprocess.run([sys.executable, "-m", "slipcas", *argv, "--quiet", "--no-figures"], capture_output=True,
                           text=True, timeout=180)
    finally:
        again.stop()
    assert r.returncode == 0, r.stderr
    assert _runs_done(r.stdout) == 64 - 2 * saved  # only the chunks not saved
    assert (out / "table.txt").read_bytes() == reference


def test_second_client_refused_then_first_killed_and_rerun_resumes(shared, reference, tmp_path, clients, capsys):
    """Two clients on one folder: the folder lock refuses the second at once. Then the
    first client is killed (SIGKILL) mid-study: the rerun resumes from the folder."""
    out = tmp_path / "study"
    study = [*STUDY[:STUDY.index("--chunk-size")], "--chunk-size", "1", *STUDY[STUDY.index("--chunk-size") + 2:]]
    argv = [*study, "--out", str(out), "--scheduler", shared.address]  # 64 chunks: time to do all this
    p = _cli(argv)
    clients.append(p)
    _wait_chunks(out, 2, p)
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "another study is running" in err
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(10)
    saved = _done(out)
    assert 0 < saved < 64
    r = subprocess.run([sys.executable, "-m", "slipcas", *argv], capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    assert _runs_done(r.stdout) <= 64 - saved  # only what was not saved
    assert (out / "table.txt").read_bytes() == reference
