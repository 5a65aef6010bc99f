"""Saving and loading analysis results (``.npz``: arrays as they are, everything else as
one JSON string), so a result computed once is reloaded and plotted later."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from slipcas.errors import ArgumentError
from slipcas.figures import short_repr

#: result classes by their ``kind`` tag (filled by :class:`Result` subclasses)
RESULT_TYPES: dict[str, type[Result]] = {}


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


class Result:
    """Mixin of the analysis dataclasses: :meth:`save` and :meth:`load` (``.npz``)."""

    kind: ClassVar[str] = ""
    #: set by ``@dataclass`` on each subclass (declared so that type checkers see a dataclass)
    __dataclass_fields__: ClassVar[dict[str, Any]]

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if cls.kind:
            RESULT_TYPES[cls.kind] = cls
        if "__repr__" not in cls.__dict__:  # before @dataclass, which then keeps this one
            cls.__repr__ = Result.__repr__

    def __repr__(self) -> str:
        """One line: the fields, arrays by shape (not every value)."""
        return short_repr(self, [f.name for f in dataclasses.fields(self)])

    def save(self, path: str | Path) -> Path:
        """Write the result to ``path`` (``.npz``; the suffix is added if missing); return
        the path written."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        arrays: dict[str, np.ndarray] = {}
        meta: dict[str, Any] = {"kind": self.kind}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                arrays[f.name] = v
            else:
                meta[f.name] = _plain(v)
        # (numpy's stub reads **arrays as possibly naming its allow_pickle flag)
        np.savez_compressed(path, __meta__=np.array(json.dumps(meta)), **arrays)  # type: ignore[arg-type]
        return path

    @classmethod
    def load(cls, path: str | Path):
        """Read a result written by :meth:`save`.

        Raises
        ------
        ArgumentError
            The file is missing, not a saved result or of another kind.
        """
        return load_result(path, cls)


def load_result(path: str | Path, expected: type[Result] | None = None) -> Result:
    """Read any analysis result written by ``save`` (the class comes from the file).

    Raises
    ------
    ArgumentError
        A ``ValueError``: the file is missing, unreadable, not a slipcas analysis result,
        or (with ``expected``) of another kind.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise ArgumentError(f"no result file {path}") from None
    except (OSError, ValueError) as exc:
        raise ArgumentError(f"{path} is not a saved analysis result (.npz): {exc}") from None
    if "__meta__" not in arrays:
        raise ArgumentError(f"{path} is not a saved slipcas analysis result (no metadata)")
    try:
        meta = json.loads(str(arrays.pop("__meta__")))
        cls = RESULT_TYPES[meta.pop("kind")]
    except (ValueError, KeyError) as exc:
        raise ArgumentError(f"{path} is not a saved slipcas analysis result ({exc})") from None
    if expected is not None and expected.kind and cls is not expected:
        raise ArgumentError(f"{path} holds a {cls.__name__}, not a {expected.__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    values = {k: v for k, v in {**meta, **arrays}.items() if k in names}
    missing = names - set(values)
    if missing:
        raise ArgumentError(f"{path} lacks the field(s) {sorted(missing)} of {cls.__name__}")
    return cls(**values)
