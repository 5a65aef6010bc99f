"""The shipped example logs and the package docstring's examples."""
import re

import numpy as np
import pytest

import slipcas.identification as ident
from slipcas.identification import EXAMPLE_READ_OPTIONS, example_logs, read_hop_log, synthesize_hop_log
from slipcas.identification.synthetic import EXAMPLE_RECIPE, RAW_EXAMPLE_RECIPE


def docstring_blocks(doc):
    """The ``::`` literal blocks of a docstring, dedented."""
    blocks, cur, inside = [], [], False
    for line in doc.splitlines():
        if line.rstrip().endswith("::"):
            inside, cur = True, []
            continue
        if inside:
            if line.strip() == "" and not cur:
                continue
            if line.startswith("    ") or line.strip() == "":
                cur.append(line[4:])
                continue
            blocks.append("\n".join(cur))
            inside = False
    if inside and cur:
        blocks.append("\n".join(cur))
    return blocks


def test_package_docstring_examples_run(capsys):
    blocks = docstring_blocks(ident.__doc__)
    assert len(blocks) == 2
    ns = {}
    for code in blocks:
        exec(compile(code, "slipcas.identification.__doc__", "exec"), ns)
    out = capsys.readouterr().out
    assert "k" in out and "N/m" in out
    assert re.search(r"^\d+ \['held still", out.splitlines()[-1])
    assert ns["res"].n_strides >= 20


def test_example_kinds():
    thesis, raw, every = example_logs(), example_logs("raw"), example_logs("all")
    assert [p.name for p in thesis] == [f"hop_table42_{i}.csv" for i in range(5)]
    assert [p.name for p in raw] == sorted(RAW_EXAMPLE_RECIPE)
    assert sorted(every) == sorted(thesis + raw)
    with pytest.raises(ValueError, match="kind must be one of"):
        example_logs("real")


@pytest.mark.parametrize("name", sorted(RAW_EXAMPLE_RECIPE))
def test_raw_examples_regenerate_and_read(name):
    path = next(p for p in example_logs("raw") if p.name == name)
    s = synthesize_hop_log(**RAW_EXAMPLE_RECIPE[name])
    assert s.read_options == EXAMPLE_READ_OPTIONS[name]
    log = read_hop_log(path, **EXAMPLE_READ_OPTIONS[name])
    np.testing.assert_allclose(log.t, s.t, atol=1e-6)  # file rounding: us / 1e-3 ms
    res = 1 / 5000 if "counts" in name else 1e-7
    np.testing.assert_allclose(log.z, s.z, atol=res)
    kinds = {k for _, _, k in s.excluded}
    assert {"held", "lift", "rest", "glitch"} <= kinds


def test_thesis_examples_unchanged():
    path = example_logs()[2]
    s = synthesize_hop_log(**EXAMPLE_RECIPE[2])
    log = read_hop_log(path)
    np.testing.assert_allclose(log.z, s.z, atol=1e-7)
