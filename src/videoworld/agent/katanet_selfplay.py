"""Batched katanet self-play: many games advance together, one network forward for every board to move.

KataGo's own self-play gets its diversity from sampling the first moves of a game with a temperature;
so does this: moves before ``temperature_moves`` are drawn from the raw policy with ``temperature``,
later moves are the policy's argmax (optionally after ``opening_moves`` uniform random moves, as the
engine generator does). A game ends with two passes, the move cap, or a resignation when the side to
move's win probability stays below ``resign`` for ``resign_moves`` of its own turns in a row, from
move ``resign_after`` on (off with ``resign=0``). Finished boards are scored by area after removing the
chains the ownership head (8 symmetries) gives to the other colour (``agent.katanet.dead_stones``).

Reproducibility: game ``j``'s random draws come from ``(seed, j, attempt)`` alone and its network
inputs do not depend on the other boards of the batch (each row of a batched forward is computed on
its own), so a chunk of games is the same whatever shard or worker plays it. A game that repeats one
already finished in the chunk is replayed with the next ``attempt`` (at most 4).

Spec: ``katanet[:PATH][@temperature=0.8][@temperature_moves=12][@resign=0.02][@resign_moves=3]
[@resign_after=40][@bf16=0|1][@compile=0][@device=D]``; without ``@bf16`` the forward runs in bfloat16 where the
hardware has bfloat16 instructions (CUDA, AMX / AVX-512 BF16 CPUs) and in float32 elsewhere (``hardware``).
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field, replace

import numpy as np

from ..data.selfplay import register_batched
from ..errors import BadValue
from ..go.board import BLACK, WHITE, Board
from ..go.players import RandomPlayer
from ..go.records import GameRecord
from ..hardware import choose_bf16
from ..specs import parse_options
from .katanet import KataNetEvaluator, choose_move, dead_stones, default_device, flag

MAX_ATTEMPTS = 4


@dataclass(frozen=True)
class SelfPlaySettings:
    path: str | None = None
    temperature: float = 0.8  # for the first ``temperature_moves`` moves (KataGo-style opening diversity)
    temperature_moves: int = 12
    resign: float = 0.0  # resign below this win probability (0: never)
    resign_moves: int = 3  # ... for this many own turns in a row
    resign_after: int = 40  # ... and not before this many moves (a video needs its middle game)
    bf16: bool | None = None  # None: bfloat16 autocast where the hardware has it (``hardware.speed_choices``)
    compile: bool = False
    device: str | None = None

    @classmethod
    def parse(cls, spec: str) -> SelfPlaySettings:
        kind, _, arg = spec.partition(":")
        if kind != "katanet":
            raise BadValue(f"batched self-play needs a katanet spec, got {spec!r}")
        known = {"temperature": float, "temperature_moves": int, "resign": float, "resign_moves": int,
                 "resign_after": int, "bf16": flag, "compile": flag, "device": str}
        path, kw = parse_options(arg, known, "katanet self-play")
        return cls(path=path or None, **kw)


@dataclass
class _Game:
    j: int
    attempt: int
    board: Board
    rng: np.random.Generator
    opener: RandomPlayer
    low: dict = field(default_factory=lambda: {BLACK: 0, WHITE: 0})  # own turns in a row below ``resign``
    result: str = ""

    @property
    def over(self) -> bool:
        return bool(self.result) or self.board.passes >= 2


def _new_game(cfg, j: int, attempt: int) -> _Game:
    rng = random.Random(f"{cfg.seed}/{j}/{attempt}")
    return _Game(j, attempt, Board(cfg.size, komi=cfg.komi), np.random.default_rng(rng.randrange(2**63)),
                 RandomPlayer(rng.randrange(2**31)))


def _choose(g: _Game, policy: np.ndarray, s: SelfPlaySettings) -> int:
    sampled = len(g.board.history) < s.temperature_moves
    return choose_move(policy, s.temperature if sampled else 0.0, g.rng)


def _step(games: list[_Game], cfg, s: SelfPlaySettings, ev: KataNetEvaluator) -> None:
    """One move in every game: random opening moves, then one batched forward for the rest."""
    net_games = []
    for g in games:
        if len(g.board.history) < cfg.opening_moves:
            g.board.play(g.opener.genmove(g.board, g.board.to_play))
        else:
            net_games.append(g)
    outs = ev.evaluate([g.board for g in net_games]) if net_games else []
    for g, out in zip(net_games, outs):
        colour = g.board.to_play
        sure = s.resign > 0 and len(g.board.history) >= s.resign_after and out.win < s.resign
        g.low[colour] = g.low[colour] + 1 if sure else 0
        if s.resign > 0 and g.low[colour] >= s.resign_moves:
            g.result = f"{'W' if colour == BLACK else 'B'}+R"
            continue
        g.board.play(_choose(g, out.policy, s))


def _record(g: _Game, cfg, name: str) -> GameRecord:
    return GameRecord(size=cfg.size, komi=cfg.komi, moves=list(g.board.history), result=g.result, black=name,
                      white=name, rules="chinese", source=name, name=f"{cfg.prefix}-{g.j:07d}")


def _score(games: list[_Game], scorer: KataNetEvaluator | None) -> None:
    """Area results for the games that ended without a resignation (dead chains by the ownership head)."""
    todo = [g for g in games if not g.result]
    if not todo:
        return
    outs = scorer.evaluate([g.board for g in todo]) if scorer else [None] * len(todo)
    for g, out in zip(todo, outs):
        dead = dead_stones(g.board, out.ownership) if out is not None else []
        g.result = g.board.score(dead).result()


def play_batch(cfg, js: list[int]) -> tuple[list[GameRecord], int]:
    """Play games ``js`` of ``cfg`` (a ``GenerateConfig`` with one katanet engine) together.

    Returns the distinct finished records in ``js`` order and the number of repeats replayed."""
    s = SelfPlaySettings.parse(cfg.engine[0])
    if cfg.scorer not in (None, "katanet"):
        raise BadValue(f"batched katanet self-play scores with the network (--scorer katanet or none), "
                         f"not {cfg.scorer!r}")
    ev = KataNetEvaluator(s.path, s.device, bf16=choose_bf16(s.device or default_device(), s.bf16),
                          compile=s.compile)
    scorer = KataNetEvaluator(s.path, s.device, symmetries=8) if cfg.scorer else None
    active = [_new_game(cfg, j, 0) for j in js]
    done: dict[int, GameRecord] = {}
    seen: set = set()
    repeats = 0
    while active:
        _step(active, cfg, s, ev)
        ended = [g for g in active if g.over or len(g.board.history) >= cfg.max_moves]
        if not ended:
            continue
        _score(ended, scorer)
        ended_ids = {id(g) for g in ended}
        active = [g for g in active if id(g) not in ended_ids]
        for g in ended:
            rec = _record(g, cfg, cfg.engine[0])
            if rec.key() in seen and g.attempt + 1 < MAX_ATTEMPTS:
                repeats += 1
                active.append(_new_game(cfg, g.j, g.attempt + 1))
            elif rec.key() not in seen:
                seen.add(rec.key())
                done[g.j] = rec
    return [done[j] for j in js if j in done], repeats


def play_on(records: list[GameRecord], spec: str, max_moves: int, scorer: bool = True) -> list[GameRecord]:
    """``records`` with every game that ended by resignation played on from where it stopped.

    The position at the resignation, with its history, is played to two passes or ``max_moves`` by the
    network's argmax (``spec``'s temperature applies only before its ``temperature_moves``, long past at a
    resignation) without resigning, then scored by area like any finished game. Every other record comes back
    unchanged. A played-on record keeps its name and moves; its ``source`` says from which move it was played on."""
    s = replace(SelfPlaySettings.parse(spec), resign=0.0)
    ev = KataNetEvaluator(s.path, s.device, bf16=choose_bf16(s.device or default_device(), s.bf16),
                          compile=s.compile)
    resigned = [i for i, r in enumerate(records) if r.result.upper().endswith("+R")]
    games = {i: _resumed(records[i], i) for i in resigned}
    active = [g for g in games.values() if not g.over and len(g.board.history) < max_moves]
    while active:
        _step(active, _NO_OPENING, s, ev)
        active = [g for g in active if not g.over and len(g.board.history) < max_moves]
    _score(list(games.values()), KataNetEvaluator(s.path, s.device, symmetries=8) if scorer else None)
    out = list(records)
    for i, g in games.items():
        r = records[i]
        out[i] = replace(r, moves=list(g.board.history), result=g.result,
                         source=f"{r.source} played on from move {len(r.moves)}")
    return out


@dataclass(frozen=True)
class _NoOpening:
    opening_moves: int = 0


_NO_OPENING = _NoOpening()


def _resumed(rec: GameRecord, i: int) -> _Game:
    board = rec.board_at(len(rec.moves))
    return _Game(i, 0, board, np.random.default_rng(i), RandomPlayer(i))


def register() -> None:
    """Make ``katanet`` self-play batched in ``data.selfplay.generate``."""
    register_batched("katanet", play_batch)
