"""One registry mechanism for the project's plugins: players, oracles, robot policies, batched self-play
runners and training tasks.

A lower layer names a kind that a higher layer implements (``katanet`` players live in ``agent/``, the
registry in ``go/``) by listing its module in ``lazy``: the first time the kind is asked for, the module is
imported and its ``register()`` fills the registry. Nothing is imported before it is needed.
"""

from __future__ import annotations

import importlib
from typing import Generic, TypeVar

from .errors import BadValue

T = TypeVar("T")


class Registry(Generic[T]):
    """``kind -> factory`` for one sort of plugin (``what`` names it in error messages)."""

    def __init__(self, what: str, entries: dict[str, T] | None = None, lazy: dict[str, str] | None = None,
                 builtin: tuple[str, ...] = ()):
        self.what, self.lazy, self.builtin = what, dict(lazy or {}), builtin
        self._entries: dict[str, T] = dict(entries or {})

    def register(self, kind: str, factory: T) -> None:
        self._entries[kind] = factory

    def get(self, kind: str) -> T | None:
        """The factory of ``kind``, importing its module first when ``kind`` is lazy; None when unknown."""
        if kind not in self._entries and kind in self.lazy:
            importlib.import_module(self.lazy[kind]).register()
        return self._entries.get(kind)

    def require(self, kind: str, spec: str | None = None) -> T:
        """Like ``get``, but an unknown kind is a ``BadValue`` that lists the known ones."""
        found = self.get(kind)
        if found is None:
            raise self.unknown(spec or kind)
        return found

    def unknown(self, spec: str) -> BadValue:
        """The error for a spec whose kind is neither built in nor registered."""
        return BadValue(f"unknown {self.what} {spec!r} (known: {', '.join(self.kinds())})")

    def kinds(self) -> list[str]:
        """Every kind this registry can make: built-in ones, registered ones and lazy ones."""
        return list(dict.fromkeys([*self.builtin, *sorted(self._entries), *sorted(self.lazy)]))

    def __contains__(self, kind: str) -> bool:
        return kind in self._entries or kind in self.lazy
