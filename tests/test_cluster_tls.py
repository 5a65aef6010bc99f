"""Mutual TLS on a real Dask cluster (127.0.0.1): certificates made here (a CA, a
certificate it signs for the scheduler, workers and client, and a second CA's certificate
for an intruder). The study runs through ``--scheduler tls://`` with ``--tls-ca-file
--tls-cert --tls-key`` and gives the process pool's table; a worker or a client whose
certificate the CA did not sign is refused."""
from __future__ import annotations

import datetime
import time

import pytest

from slipcas.cli import main

pytest.importorskip("distributed")
x509 = pytest.importorskip("cryptography.x509")
from _dask_cluster import LocalDask  # noqa: E402

STUDY = ["study", "--model", "slip", "--size", "smoke", "--chunk-size", "8", "--quiet", "--no-figures"]


def _key():
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1())


def _name(cn):
    from cryptography.x509.oid import NameOID

    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _cert(subject, key, issuer, issuer_key, ca: bool):
    import ipaddress

    from cryptography.hazmat.primitives import hashes

    now = datetime.datetime.now(datetime.timezone.utc)
    b = (x509.CertificateBuilder().subject_name(_name(subject)).issuer_name(_name(issuer))
         .public_key(key.public_key()).serial_number(x509.random_serial_number())
         .not_valid_before(now - datetime.timedelta(minutes=5)).not_valid_after(now + datetime.timedelta(days=1))
         .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))
    if not ca:
        b = b.add_extension(x509.SubjectAlternativeName([x509.DNSName("localhost"),
                                                         x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
                            critical=False)
    return b.sign(issuer_key, hashes.SHA256())


def _write(folder, name, key, cert):
    from cryptography.hazmat.primitives import serialization

    (folder / f"{name}.key").write_bytes(key.private_bytes(serialization.Encoding.PEM,
                                                           serialization.PrivateFormat.PKCS8,
                                                           serialization.NoEncryption()))
    (folder / f"{name}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return str(folder / f"{name}.pem"), str(folder / f"{name}.key")


@pytest.fixture(scope="module")
def certificates(tmp_path_factory):
    d = tmp_path_factory.mktemp("pki")
    ca_key, rogue_key = _key(), _key()
    ca = _cert("slipcas test CA", ca_key, "slipcas test CA", ca_key, True)
    rogue = _cert("another CA", rogue_key, "another CA", rogue_key, True)
    ca_pem, _ = _write(d, "ca", ca_key, ca)
    rogue_pem, _ = _write(d, "rogue_ca", rogue_key, rogue)
    k = _key()
    node_pem, node_key = _write(d, "node", k, _cert("node", k, "slipcas test CA", ca_key, False))
    k2 = _key()
    bad_pem, bad_key = _write(d, "intruder", k2, _cert("intruder", k2, "another CA", rogue_key, False))
    return dict(good=dict(ca=ca_pem, cert=node_pem, key=node_key),
                # the intruder trusts the right CA but presents a certificate of another one
                bad=dict(ca=ca_pem, cert=bad_pem, key=bad_key))


def test_study_over_mutual_tls_and_intruders_refused(certificates, tmp_path, capsys, monkeypatch):
    good, bad = certificates["good"], certificates["bad"]
    ref = tmp_path / "ref"
    assert main([*STUDY, "--out", str(ref), "--jobs", "1"]) == 0
    c = LocalDask(tmp_path / "cluster", n_workers=3, scheme="tls", tls=good, worker_tls=[good, good, bad])
    c.root.mkdir()
    try:
        c.start()
        c.wait_workers(2)
        time.sleep(1)  # time for the intruder to try
        with c.client() as client:
            workers = client.scheduler_info()["workers"]
        assert len(workers) == 2  # the worker with the other CA's certificate never joined
        out = tmp_path / "study"
        tls = ["--tls-ca-file", good["ca"], "--tls-cert", good["cert"], "--tls-key", good["key"]]
        assert main([*STUDY, "--out", str(out), "--scheduler", c.address, *tls]) == 0
        assert (out / "table.txt").read_bytes() == (ref / "table.txt").read_bytes()
        # a client with the intruder's certificate cannot connect: one line, exit 1
        monkeypatch.setattr("slipcas.cluster.CONNECT_TIMEOUT", 3.0)
        capsys.readouterr()
        intruder = ["--tls-ca-file", bad["ca"], "--tls-cert", bad["cert"], "--tls-key", bad["key"]]
        code = main([*STUDY, "--out", str(tmp_path / "intruder"), "--scheduler", c.address, *intruder])
        err = capsys.readouterr().err.strip()
        assert code == 1 and len(err.splitlines()) == 1 and "cannot reach the Dask scheduler" in err, err
        assert not (tmp_path / "intruder" / "runs.csv").exists()
        log = c.log(2).lower()
        assert "ssl" in log or "certificate" in log or "tls" in log
    finally:
        c.stop()
