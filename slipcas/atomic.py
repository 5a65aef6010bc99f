"""Writing a file all-or-nothing: readers see the old file or the whole new one, never a
half-written one (a crash, a full disk or a second process writing at the same time)."""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["replacing", "umask_mode"]


def umask_mode(base: int = 0o666) -> int:
    """``base & ~umask``: the permission bits ``open()`` would give a new file."""
    mask = os.umask(0o022)  # reading the umask means setting it; put it straight back
    os.umask(mask)
    return base & ~mask


@contextmanager
def replacing(path: str | os.PathLike, mode: int | None = None) -> Iterator[str]:
    """Yield a temporary path beside ``path``; on success move it onto ``path``.

    The temporary file is created in the same folder (so ``os.replace`` is atomic), keeps
    ``path``'s suffix (so writers that choose a format by extension, like matplotlib's
    ``savefig``, see the right one) and gets permission bits ``mode`` (default: those of
    a new file under the user's umask, :func:`umask_mode`; ``mkstemp``'s own 0600 is never
    left on an output).
    On any error it is removed and ``path`` is left as it was.

    Example::

        with replacing("fit.png") as tmp:
            fig.savefig(tmp)
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=path.suffix or ".tmp",
                               dir=path.parent if str(path.parent) else ".")
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, umask_mode() if mode is None else mode)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
