"""Oracles: the best move of a position and a value for its legal moves (Video-GoBench's labels).

- ``pachi:PLAYOUTS`` — Pachi's ``pachi-evaluate COLOUR``: an MCTS win rate for *every* legal move.
- ``gnugo:LEVEL`` — GNU Go's ``top_moves_COLOUR``: best move plus move values (points, not win rates)
  for up to 10 candidates; other moves have no value.
- ``katanet[:MODEL][@symmetries=8]`` — KataGo's network run natively in PyTorch, no search: the policy's best
  move, the policy, and a win rate for every legal move (``videoworld.agent.katanet``).
- ``katago`` — KataGo's ``kata-search_analyze`` (optional; needs a ``katago`` binary and model).

Values are from the side to move's point of view; ``values[N*N]`` is the pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from ..registry import Registry
from ..specs import parse_spec
from .board import PASS, Board
from .coords import colour_to_str, from_gtp
from .players import EnginePlayer, gnugo_argv, katago_argv, pachi_argv


@dataclass
class Analysis:
    best: int  # flat point or PASS
    values: dict = field(default_factory=dict)  # point -> value (higher is better for the mover)
    policy: dict | None = None  # point -> prior probability, where the oracle has one
    value_kind: str = "winrate"


class Oracle(Protocol):
    name: str

    def analyze(self, board: Board, colour: int) -> Analysis: ...

    def close(self) -> None: ...


def _parse_vertex_values(text: str, size: int) -> dict:
    vals = {}
    toks = text.split()
    for v, x in zip(toks[0::2], toks[1::2]):
        try:
            vals[from_gtp(v, size)] = float(x)
        except ValueError:
            continue
    return vals


class _EngineOracle:
    """An oracle that asks a GTP engine (started once, closed by ``close``)."""

    def __init__(self, name: str, argv: list[str], settings: dict, timeout: float):
        self.name, self.settings = name, settings
        self.engine = EnginePlayer(name, argv, timeout=timeout)

    def close(self):
        self.engine.close()


class PachiOracle(_EngineOracle):
    value_kind = "winrate"

    def __init__(self, playouts: int = 5000, seed: int | None = 1, timeout: float = 1800.0):
        super().__init__(f"pachi:{playouts}", pachi_argv(playouts, seed),
                         {"engine": "pachi", "playouts": playouts, "seed": seed, "command": "pachi-evaluate"}, timeout)

    def analyze(self, board: Board, colour: int) -> Analysis:
        text = self.engine.send(f"pachi-evaluate {colour_to_str(colour)}", board=board)
        vals = {p: v for p, v in _parse_vertex_values(text, board.size).items() if p != PASS}
        if not vals:
            return Analysis(PASS, {}, value_kind="winrate")
        best = max(vals, key=vals.get)
        return Analysis(best, vals, value_kind="winrate")


class GnuGoOracle(_EngineOracle):
    value_kind = "move_value"

    def __init__(self, level: int = 10, seed: int | None = 1, timeout: float = 600.0):
        super().__init__(f"gnugo:{level}", gnugo_argv(level, seed),
                         {"engine": "gnugo", "level": level, "seed": seed, "command": "top_moves"}, timeout)

    def analyze(self, board: Board, colour: int) -> Analysis:
        side = "black" if colour == 1 else "white"
        vals = _parse_vertex_values(self.engine.send(f"top_moves_{side}", board=board), board.size)
        if not vals:
            return Analysis(PASS, {}, value_kind="move_value")
        return Analysis(max(vals, key=vals.get), vals, value_kind="move_value")


class KataGoOracle(_EngineOracle):
    """``kata-search_analyze COLOUR`` gives one search's ``info move V visits N winrate W prior P ...`` lines."""

    value_kind = "winrate"

    def __init__(self, model: str | None = None, visits: int | None = None, timeout: float = 600.0):
        super().__init__("katago" + (f":{model}" if model else ""), katago_argv(model=model),
                         {"engine": "katago", "model": model, "visits": visits, "command": "kata-search_analyze"},
                         timeout)
        if visits:
            self.engine.send(f"kata-set-param maxVisits {visits}")

    def analyze(self, board: Board, colour: int) -> Analysis:
        text = self.engine.send(f"kata-search_analyze {colour_to_str(colour)} ownership false", board=board)
        return parse_kata_analysis(text, board.size)


def parse_kata_analysis(text: str, size: int) -> Analysis:
    """Parse KataGo's analysis lines; the best move is the one with the most visits."""
    vals, prior, visits = {}, {}, {}
    for chunk in text.split("info")[1:]:
        toks = chunk.split()
        kv = {}
        for a, b in zip(toks[0::2], toks[1::2]):
            if a == "pv":
                break
            kv[a] = b
        try:
            p = from_gtp(kv["move"], size)
        except (KeyError, ValueError):
            continue
        vals[p] = float(kv.get("winrate", "nan"))
        prior[p] = float(kv.get("prior", "nan"))
        visits[p] = int(kv.get("visits", 0))
    if not vals:
        return Analysis(PASS, {})
    best = max(visits, key=visits.get)
    return Analysis(best, {p: v for p, v in vals.items() if not math.isnan(v)}, policy=prior)


# kind -> (factory(arg, seed), describe(arg, seed)) beyond the engines; katanet registers itself when asked for
ORACLES: Registry[tuple] = Registry("oracle", builtin=("pachi:PLAYOUTS", "gnugo:LEVEL", "katago[:MODEL]"),
                                    lazy={"katanet": "videoworld.agent.katanet"})


def register_oracle(kind: str, factory, describe) -> None:
    """``factory(arg, seed) -> Oracle`` and ``describe(arg, seed) -> dict`` (its settings) under ``kind``."""
    ORACLES.register(kind, (factory, describe))


def make_oracle(spec: str, seed: int | None = 1) -> Oracle:
    kind, arg = parse_spec(spec)
    if (plugin := ORACLES.get(kind)) is not None:
        return plugin[0](arg, seed)
    if kind == "pachi":
        return PachiOracle(int(arg or 5000), seed)
    if kind == "gnugo":
        return GnuGoOracle(int(arg or 10), seed)
    if kind == "katago":
        return KataGoOracle(model=arg)
    raise ORACLES.unknown(spec)


def describe_oracle(spec: str, seed: int | None = 1) -> dict:
    """The settings ``make_oracle(spec, seed)`` uses, without starting an engine (for test-set metadata)."""
    kind, arg = parse_spec(spec)
    if (plugin := ORACLES.get(kind)) is not None:
        return plugin[1](arg, seed)
    if kind == "pachi":
        return {"engine": "pachi", "playouts": int(arg or 5000), "seed": seed, "threads": 1,
                "command": "pachi-evaluate", "value": "winrate"}
    if kind == "gnugo":
        return {"engine": "gnugo", "level": int(arg or 10), "seed": seed, "rules": "chinese",
                "command": "top_moves", "value": "move_value"}
    if kind == "katago":
        return {"engine": "katago", "model": arg, "command": "kata-search_analyze", "value": "winrate"}
    raise ORACLES.unknown(spec)
