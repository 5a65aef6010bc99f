"""slipcas.atomic.replacing: all-or-nothing file writes."""
from __future__ import annotations

import os

import pytest

from slipcas.atomic import replacing


def test_success_replaces_the_file_with_the_users_umask(tmp_path):
    # issue 28 item 9: a new file's mode under the umask (077 here: 0600), as open() gives
    target = tmp_path / "out.json"
    target.write_text("old")
    old_umask = os.umask(0o077)
    try:
        with replacing(target) as tmp:
            assert tmp.endswith(".json") and os.path.dirname(tmp) == str(tmp_path)
            with open(tmp, "w") as fh:
                fh.write("new")
    finally:
        os.umask(old_umask)
    assert target.read_text() == "new"
    assert (target.stat().st_mode & 0o777) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_error_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="writer failed"):
        with replacing(target) as tmp:
            with open(tmp, "w") as fh:
                fh.write("half")
            raise RuntimeError("writer failed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


def test_missing_folder_raises_before_anything_is_written(tmp_path):
    with pytest.raises(FileNotFoundError):
        with replacing(tmp_path / "nodir" / "x.png"):
            pass
    assert list(tmp_path.iterdir()) == []
