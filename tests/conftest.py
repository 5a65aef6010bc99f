import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def slip():
    import slipcas

    return slipcas.Slip()


@pytest.fixture(scope="session")
def tdslip():
    import slipcas

    return slipcas.TdSlip()
