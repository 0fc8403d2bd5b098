"""Player, oracle and policy specs: ``KIND[:ARG]`` and ``PATH[@key=value...]``
(``videoworld:RUN@temperature=0.5``), parsed one way."""

from __future__ import annotations

from typing import Callable

from .errors import BadValue


def parse_spec(spec: str) -> tuple[str, str | None]:
    """``"kind[:arg]"`` -> (``kind`` lower-cased, ``arg`` or None): ``gnugo:5``, ``videoworld:RUN@...``."""
    kind, _, arg = spec.strip().partition(":")
    return kind.lower(), (arg or None)


def parse_options(arg: str | None, known: dict[str, Callable[[str], object]], what: str) -> tuple[str, dict]:
    """``"PATH@k=v@..."`` -> (``PATH``, ``{k: known[k](v)}``); an unknown key names ``what`` and the known ones."""
    path, *opts = (arg or "").split("@")
    kw = {}
    for o in opts:
        k, _, v = o.partition("=")
        if k not in known:
            raise BadValue(f"unknown {what} option {k!r} (known: {', '.join(known)})")
        kw[k] = known[k](v)
    return path, kw
