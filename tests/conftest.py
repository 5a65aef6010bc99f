import os
import tempfile

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_configure(config):
    """Compiled libraries of the test session go to a cache folder of the suite's own, not
    ``~/.cache/slipcas``: whether a test runs compiled C or the CasADi VM (``compiled="auto"``
    uses the exact predictor compiled only if it is cached) must not depend on what the user
    compiled before. The folder is ``.pytest_cache/d/slipcas-libs`` and is reused across runs
    (libraries are keyed by a hash of their Function, so a reused one is always the right
    one; rebuilding the few the suite compiles costs about 1.5 s). ``SLIPCAS_TEST_CACHE``
    names another folder; without the pytest cache (``-p no:cacheprovider``) a fresh
    temporary folder is used."""
    folder = os.environ.get("SLIPCAS_TEST_CACHE")
    if not folder:
        cache = getattr(config, "cache", None)
        if cache is not None:
            folder = str(cache.mkdir("slipcas-libs"))
        else:
            folder = tempfile.mkdtemp(prefix="slipcas-test-libs-")
    os.makedirs(folder, mode=0o700, exist_ok=True)
    os.chmod(folder, 0o700)  # the cache refuses folders others can write to
    os.environ["SLIPCAS_CACHE"] = folder


@pytest.fixture(scope="session")
def slip():
    import slipcas

    return slipcas.Slip()


@pytest.fixture(scope="session")
def tdslip():
    import slipcas

    return slipcas.TdSlip()
