"""Progress bars on a terminal (issue 28, item 8, part): a terminal that reports 0 columns
(``script``, some containers and CI runners, editor shells) drew an empty bar -- tqdm sized
it to the reported width. The bar is drawn at a default width there, and stays silent when
the stream is not a terminal unless forced."""
import io
import os
import pty

import pytest

from slipcas.progress import Progress


def _draw(stream):
    with Progress(3, label="table slip", stream=stream, min_interval=0.0) as bar:
        for _ in range(3):
            bar.update(1)


@pytest.mark.skipif(not hasattr(pty, "openpty"), reason="needs a pseudo-terminal")
def test_a_terminal_of_zero_columns_still_shows_the_bar():
    master, slave = pty.openpty()  # a fresh pty reports 0 x 0
    try:
        with os.fdopen(os.dup(slave), "w") as stream:
            assert stream.isatty()
            _draw(stream)
        os.close(slave)
        slave = None
        data = b""
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:
                break
            if not chunk:
                break
            data += chunk
    finally:
        os.close(master)
        if slave is not None:
            os.close(slave)
    text = data.decode(errors="replace")
    assert "table slip" in text and "3/3" in text, repr(text)


def test_quiet_when_piped_unless_forced():
    piped = io.StringIO()
    _draw(piped)
    assert piped.getvalue() == ""
    forced = io.StringIO()
    with Progress(3, label="table slip", stream=forced, force=True, min_interval=0.0) as bar:
        bar.update(3)
    assert "3/3" in forced.getvalue() and "\r" not in forced.getvalue()
