"""Objects built once per key: the one cache idiom of the models and maps.

A :class:`BuildCache` belongs to the object whose results it holds (a model, an assembly),
never to a module, so nothing has to be reset between tests or users. Keys are hashable
records, typically a frozen options dataclass (:class:`~slipcas.maps.exact.ExactMapOptions`,
:class:`~slipcas.maps.approx.common.ApproxMapOptions`) behind a short tag.
"""
from __future__ import annotations

import threading
from typing import Any, Callable, Hashable


class BuildCache:
    """Objects built by ``builder()`` once per key. Thread-safe: concurrent callers with the
    same key get the same object; a builder may itself read the cache (re-entrant lock).
    Pickles and deep-copies as an empty cache (CasADi Functions are rebuilt on demand)."""

    def __init__(self) -> None:
        self._items: dict[Hashable, Any] = {}
        self._lock = threading.RLock()

    def get(self, key: Hashable, builder: Callable[[], Any]) -> Any:
        """The object of ``key``, built by ``builder()`` the first time it is asked for."""
        with self._lock:
            if key not in self._items:
                self._items[key] = builder()
            return self._items[key]

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items

    def __len__(self) -> int:
        return len(self._items)

    def __reduce__(self):
        return (BuildCache, ())
